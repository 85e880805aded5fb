file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE speculum_core embree)
  # Lets the benchmarks find ../shared/scenes when run from outside the repository root.
  target_compile_definitions(${name} PRIVATE SPECULUM_REPO_ROOT="${PROJECT_SOURCE_DIR}")
endforeach()

# bench_raycast counts and records the renderer's rays by wrapping the two Accel entry points at
# link time (GNU ld --wrap), so the renderer itself carries no counter.
if(TARGET bench_raycast)
  target_link_options(bench_raycast PRIVATE
    "LINKER:--wrap=_ZNK8speculum5Accel9intersectERKNS_3RayERNS_14PreliminaryHitE"
    "LINKER:--wrap=_ZNK8speculum5Accel8occludedERKNS_3RayE")
endif()
