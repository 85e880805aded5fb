# libFuzzer targets (make fuzz): configure with clang and
# -DSPECULUM_BUILD_FUZZ=ON -DSPECULUM_SANITIZE=fuzzer-no-link,address,undefined so that the core
# library is instrumented; the targets link libFuzzer's main.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SPECULUM_BUILD_FUZZ needs clang (libFuzzer): configure with CXX=clang++ "
                      "(make fuzz does this in build-fuzz)")
endif()
if(NOT SPECULUM_SANITIZE MATCHES "fuzzer-no-link")
  message(WARNING "SPECULUM_BUILD_FUZZ without SPECULUM_SANITIZE=fuzzer-no-link,...: the core "
                  "library is not coverage-instrumented and fuzzing is blind")
endif()
set(speculum_fuzz_targets xml obj ply serialized image vol)
# The .vdb reader exists only in a build with OpenVDB (SPECULUM_OPENVDB).
if(SPECULUM_OPENVDB)
  list(APPEND speculum_fuzz_targets vdb)
endif()
foreach(target ${speculum_fuzz_targets})
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE speculum_core)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
