# libFuzzer harness, built only with -Dfuzz=true by clang (make check does so in build-fuzz/).
fuzz_api = executable('fuzz_api', 'fuzz_api.c', dependencies : [ifpm_dep, m_dep],
                      c_args : ['-fsanitize=fuzzer'], link_args : ['-fsanitize=fuzzer'])
# The scene engine's harness: scene texts (seed corpus in tests/fuzz/scene_corpus).
fuzz_scene = executable('fuzz_scene', 'fuzz_scene.c', dependencies : [ifpm_dep, m_dep],
                        c_args : ['-fsanitize=fuzzer'], link_args : ['-fsanitize=fuzzer'])
