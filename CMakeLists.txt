cmake_minimum_required(VERSION 3.22)
project(speculum VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(SPECULUM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SPECULUM_BUILD_BENCH "Build the benchmarks" ON)
option(SPECULUM_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (clang only; see make fuzz)" OFF)
option(SPECULUM_SANITIZE "Sanitizers to enable (address,undefined | thread)" "")
# Distributed rendering over MPI (issue 11; core/distributed.h): `mpirun -n N speculum render`.
# ON by default when an MPI implementation is found (Debian: libopenmpi-dev), else the build is
# the single-process one; -DSPECULUM_MPI=OFF builds without MPI even where it is installed.
option(SPECULUM_MPI "Distributed rendering with MPI (needs libopenmpi-dev)" ON)
# OpenVDB density grids for heterogeneous media (issue 7; medium/volume_vdb.cpp, the one source
# file that includes OpenVDB): ON by default when Debian's libopenvdb-dev (with the Boost headers
# it needs but does not depend on: libboost-dev, libboost-iostreams-dev) is installed, else a
# scene naming a .vdb grid fails with a SceneError saying the build lacks OpenVDB.
option(SPECULUM_OPENVDB "OpenVDB density grids (needs libopenvdb-dev)" ON)

if(SPECULUM_SANITIZE)
  add_compile_options(-fsanitize=${SPECULUM_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${SPECULUM_SANITIZE})
  # ThreadSanitizer: parallel loops run on std::thread instead of the uninstrumented oneTBB
  # (src/speculum/core/parallel.h).
  if(SPECULUM_SANITIZE MATCHES "thread")
    add_compile_definitions(SPECULUM_TSAN=1)
  endif()
endif()

find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
find_package(OpenEXR 3 REQUIRED)
find_package(pugixml REQUIRED)
find_package(tinyobjloader REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PNG REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
if(SPECULUM_MPI)
  find_package(MPI COMPONENTS CXX)
  if(NOT MPI_CXX_FOUND)
    message(STATUS "SPECULUM_MPI: no MPI found (install libopenmpi-dev); building without MPI")
    set(SPECULUM_MPI OFF CACHE BOOL "Distributed rendering with MPI (needs libopenmpi-dev)" FORCE)
  endif()
endif()

if(SPECULUM_OPENVDB)
  # Debian ships FindOpenVDB.cmake (no config file, no pkg-config) beside its own FindTBB and
  # FindOpenEXR; the module path is set only inside this function so that those do not replace
  # the project's finds. The module find_package()s its dependencies REQUIRED, so they are
  # checked quietly first: a missing one turns the option off instead of failing the configure.
  function(speculum_find_openvdb)
    find_path(SPECULUM_OPENVDB_HEADER openvdb/openvdb.h)
    find_path(SPECULUM_BOOST_HEADER boost/numeric/conversion/conversion_traits.hpp)
    find_package(Boost QUIET COMPONENTS iostreams)
    find_path(SPECULUM_OPENVDB_MODULE FindOpenVDB.cmake
              PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB
                    /usr/local/lib/cmake/OpenVDB /usr/lib/cmake/OpenVDB NO_DEFAULT_PATH)
    if(SPECULUM_OPENVDB_HEADER AND SPECULUM_BOOST_HEADER AND Boost_FOUND AND SPECULUM_OPENVDB_MODULE)
      list(PREPEND CMAKE_MODULE_PATH ${SPECULUM_OPENVDB_MODULE})
      find_package(OpenVDB QUIET)
    endif()
    if(NOT TARGET OpenVDB::openvdb)
      message(STATUS "SPECULUM_OPENVDB: OpenVDB not found (install libopenvdb-dev libboost-dev "
                     "libboost-iostreams-dev); building without .vdb grids")
      set(SPECULUM_OPENVDB OFF CACHE BOOL "OpenVDB density grids (needs libopenvdb-dev)" FORCE)
    else()
      message(STATUS "SPECULUM_OPENVDB: OpenVDB ${OpenVDB_VERSION}")
    endif()
  endfunction()
  speculum_find_openvdb()
endif()

add_subdirectory(src)
if(SPECULUM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(SPECULUM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(SPECULUM_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
