#include <ifpm/ifpm_version.h>

extern "C" IFPM_API const char *ifpm_version(void) { return IFPM_VERSION_STRING; }
