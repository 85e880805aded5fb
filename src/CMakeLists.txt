# The core library holds everything but the command line; the app links it.
file(GLOB_RECURSE SPECULUM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/speculum/*.cpp)
list(FILTER SPECULUM_SOURCES EXCLUDE REGEX ".*/speculum/app/.*")
# core/distributed.h: with SPECULUM_MPI the MPI implementation, in a library of its own so that
# no other file is compiled with MPI's flags (the rest of the build is the same either way);
# without it the one-rank implementation.
list(FILTER SPECULUM_SOURCES EXCLUDE REGEX ".*/speculum/core/distributed_mpi\\.cpp$")
if(SPECULUM_MPI)
  list(FILTER SPECULUM_SOURCES EXCLUDE REGEX ".*/speculum/core/distributed_serial\\.cpp$")
endif()
# medium/volume_vdb.cpp (OpenVDB grids): the one file that includes OpenVDB, in a library of its
# own like MPI's; without SPECULUM_OPENVDB, volume_vdb_none.cpp reports that the build lacks it.
list(FILTER SPECULUM_SOURCES EXCLUDE REGEX ".*/speculum/medium/volume_vdb\\.cpp$")
if(SPECULUM_OPENVDB)
  list(FILTER SPECULUM_SOURCES EXCLUDE REGEX ".*/speculum/medium/volume_vdb_none\\.cpp$")
endif()

add_library(speculum_core STATIC ${SPECULUM_SOURCES})
target_include_directories(speculum_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(speculum_core PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_link_libraries(speculum_core
  PUBLIC fmt::fmt TBB::tbb Threads::Threads
  PRIVATE embree OpenEXR::OpenEXR pugixml::pugixml tinyobjloader::tinyobjloader
          ZLIB::ZLIB PNG::PNG PkgConfig::STB)
if(SPECULUM_MPI)
  add_library(speculum_mpi STATIC ${CMAKE_CURRENT_SOURCE_DIR}/speculum/core/distributed_mpi.cpp)
  target_include_directories(speculum_mpi PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(speculum_mpi PRIVATE -Wall -Wextra -Wno-unused-parameter)
  # PRIVATE: MPI's compile flags stay on this library (static: its link flags still propagate).
  target_link_libraries(speculum_mpi PRIVATE fmt::fmt MPI::MPI_CXX Threads::Threads)
  target_link_libraries(speculum_core PRIVATE speculum_mpi)
endif()
if(SPECULUM_OPENVDB)
  add_library(speculum_vdb STATIC ${CMAKE_CURRENT_SOURCE_DIR}/speculum/medium/volume_vdb.cpp)
  target_include_directories(speculum_vdb PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(speculum_vdb PRIVATE -Wall -Wextra -Wno-unused-parameter)
  target_link_libraries(speculum_vdb PRIVATE fmt::fmt OpenVDB::openvdb)
  target_link_libraries(speculum_core PRIVATE speculum_vdb)
endif()

file(GLOB SPECULUM_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/speculum/app/*.cpp)
add_executable(speculum ${SPECULUM_APP_SOURCES})
target_compile_options(speculum PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_link_libraries(speculum PRIVATE speculum_core CLI11::CLI11)
