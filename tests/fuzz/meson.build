# libFuzzer harness
