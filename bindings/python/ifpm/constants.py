"""The enum values of the C headers, each under its C name minus the prefix (EDOM) and under
its C name (IFPM_EDOM)."""

# ifpm_errno.h: status codes
SUCCESS = 0
EINVAL = 1   # invalid argument: NULL, size 0, dim not 1..3, h <= 0, bad name
EDOM = 2     # NaN or Inf in input data, negative or zero volume
EBADLEN = 3  # sizes do not match (particles vs approximator vs kernel, array lengths)
ENOMEM = 4
ESING = 5    # a local system is singular and no stable fallback was allowed
ESTATE = 6   # call out of order, e.g. apply before init, or use of a closed object

# ifpm_approx.h: per-particle diagnostic flags (bits)
FLAG_OK = 0
FLAG_ILL_CONDITIONED = 1 << 0   # condition number above COND_MAX: fallback used
FLAG_STENCIL_REPAIRED = 1 << 1  # IFPM: nearest set was degenerate, another was chosen
FLAG_REDUCED_ORDER = 1 << 2     # gradient could not be recovered: value only
FLAG_ISOLATED = 1 << 3          # no neighbour besides itself
FLAG_EXTRAPOLATED = 1 << 4      # a target outside the sources' bounding box
FLAG_LAPLACIAN_INCONSISTENT = 1 << 5  # laplacian_diagnostics(): no positive stencil exact for quadratics
FLAG_SUPPORT_WIDENED = 1 << 6   # FPM: the support was widened (PARAM_SUPPORT_REPAIR); alone, full order

# ifpm_approx.h: parameter keys
PARAM_ORDER = 1
PARAM_COND_MAX = 2
PARAM_THREADS = 3
PARAM_STRICT = 4
PARAM_STENCIL_COND = 5
PARAM_LAPLACIAN = 6
PARAM_SUPPORT_NEIGHBOURS = 7  # sph, fpm: k >= 1, supports from the distance to the k-th nearest other
PARAM_SUPPORT_FACTOR = 8      # that distance's factor: finite, > 1, default 1.5
PARAM_SUPPORT_REPAIR = 9      # fpm: 1 (default) widens a support too sparse by 1.25^s; 0: no retry
PARAM_STENCIL_SEARCH = 10     # ifpm: 1 (default) looks past an extrapolating nearest set; 0: the paper's
PARAM_MAX_ENUM = 2147483647  # not a parameter: makes every C int a valid ifpm_param

# ifpm_approx.h: values of PARAM_LAPLACIAN (ifpm_laplacian)
LAPLACIAN_AUTO = 0           # order 1: positive for fpm and ifpm, Brookshaw's for sph
LAPLACIAN_HESSIAN_TRACE = 1  # order 2 only
LAPLACIAN_POSITIVE = 2
LAPLACIAN_BROOKSHAW = 3

# ifpm_scene.h: effects and particle regions
SCENE_DIFFUSION = 0
SCENE_ADVECTION = 1
SCENE_REACTION = 2
SCENE_SOURCE = 3
SCENE_BOUNDARY = 4
SCENE_PRESSURE = 5           # the terms of a flow (a scene with a [flow] section)
SCENE_VISCOSITY = 6
SCENE_BODY_FORCE = 7
SCENE_DENSITY_DIFFUSION = 8
SCENE_SHIFTING = 9
SCENE_EFFECT_COUNT = 10
SCENE_REGION_INTERIOR = 0
SCENE_REGION_BOUNDARY = 1
SCENE_REGION_NEXT_TO_BOUNDARY = 2

ERROR_NAMES = {SUCCESS: "SUCCESS", EINVAL: "EINVAL", EDOM: "EDOM", EBADLEN: "EBADLEN",
               ENOMEM: "ENOMEM", ESING: "ESING", ESTATE: "ESTATE"}
FLAG_NAMES = {FLAG_ILL_CONDITIONED: "ILL_CONDITIONED", FLAG_STENCIL_REPAIRED: "STENCIL_REPAIRED",
              FLAG_REDUCED_ORDER: "REDUCED_ORDER", FLAG_ISOLATED: "ISOLATED",
              FLAG_EXTRAPOLATED: "EXTRAPOLATED", FLAG_LAPLACIAN_INCONSISTENT: "LAPLACIAN_INCONSISTENT",
              FLAG_SUPPORT_WIDENED: "SUPPORT_WIDENED"}
#: Names accepted by Approximator.set_param/get_param in place of the keys.
PARAM_NAMES = {PARAM_ORDER: "order", PARAM_COND_MAX: "cond_max", PARAM_THREADS: "threads",
               PARAM_STRICT: "strict", PARAM_STENCIL_COND: "stencil_cond", PARAM_LAPLACIAN: "laplacian",
               PARAM_SUPPORT_NEIGHBOURS: "support_neighbours", PARAM_SUPPORT_FACTOR: "support_factor",
               PARAM_SUPPORT_REPAIR: "support_repair", PARAM_STENCIL_SEARCH: "stencil_search"}
#: Names accepted by set_param("laplacian", ...) in place of the LAPLACIAN_* values.
LAPLACIAN_NAMES = {LAPLACIAN_AUTO: "auto", LAPLACIAN_HESSIAN_TRACE: "hessian_trace",
                   LAPLACIAN_POSITIVE: "positive", LAPLACIAN_BROOKSHAW: "brookshaw"}

#: Every constant above without its prefix; the package exports each also as IFPM_<name>.
CONSTANT_NAMES = tuple(name for name, value in list(globals().items())
                       if name.isupper() and isinstance(value, int))
for _name in CONSTANT_NAMES:
    globals()["IFPM_" + _name] = globals()[_name]
del _name


def flag_names(flags):
    """Names of the bits set in one particle's flags, e.g. ["REDUCED_ORDER", "ISOLATED"]."""
    return [name for bit, name in FLAG_NAMES.items() if int(flags) & bit]
