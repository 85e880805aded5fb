file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE speculum_core embree)
  # Lets the benchmarks find ../shared/scenes when run from outside the repository root.
  target_compile_definitions(${name} PRIVATE SPECULUM_REPO_ROOT="${PROJECT_SOURCE_DIR}")
endforeach()
