# libFuzzer targets (make fuzz): configure with clang and
# -DSPECULUM_BUILD_FUZZ=ON -DSPECULUM_SANITIZE=fuzzer-no-link,address,undefined so that the core
# library is instrumented; the targets link libFuzzer's main.
foreach(target xml obj ply serialized image)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE speculum_core)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
