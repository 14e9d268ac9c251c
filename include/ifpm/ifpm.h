/**
 * @file ifpm.h
 * @brief libifpm: meshfree particle approximation by SPH, FPM and IFPM, and scenes that
 *        simulate with them. Includes every module.
 */
#ifndef IFPM_H
#define IFPM_H

#include <ifpm/ifpm_errno.h>
#include <ifpm/ifpm_version.h>
#include <ifpm/ifpm_particles.h>
#include <ifpm/ifpm_kernel.h>
#include <ifpm/ifpm_approx.h>
#include <ifpm/ifpm_scene.h>

#endif /* IFPM_H */
