/**
 * @file ifpm_export.h
 * @brief Symbol visibility and C linkage macros shared by every public header.
 */
#ifndef IFPM_EXPORT_H
#define IFPM_EXPORT_H

/** Marks a function or variable as part of the exported ABI of libifpm.so. */
#if defined(IFPM_BUILDING_LIBRARY) && defined(__GNUC__)
#define IFPM_API __attribute__((visibility("default")))
#else
#define IFPM_API
#endif

#ifdef __cplusplus
#define IFPM_BEGIN_DECLS extern "C" { /**< opens C linkage in C++ */
#define IFPM_END_DECLS }              /**< closes C linkage in C++ */
#else
#define IFPM_BEGIN_DECLS /**< opens C linkage in C++ */
#define IFPM_END_DECLS   /**< closes C linkage in C++ */
#endif

#endif /* IFPM_EXPORT_H */
