version_conf = configuration_data()
version_conf.set('IFPM_VERSION_MAJOR', version_parts[0])
version_conf.set('IFPM_VERSION_MINOR', version_parts[1])
version_conf.set('IFPM_VERSION_PATCH', version_parts[2])
version_conf.set('IFPM_VERSION_STRING', meson.project_version())
version_header = configure_file(input : 'ifpm_version.h.in', output : 'ifpm_version.h',
                                configuration : version_conf)

public_headers = files('ifpm.h', 'ifpm_export.h', 'ifpm_errno.h', 'ifpm_particles.h',
                       'ifpm_kernel.h', 'ifpm_approx.h', 'ifpm_scene.h')
install_headers(public_headers, version_header, subdir : 'ifpm')
