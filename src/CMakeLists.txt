# The core library holds everything but the command line; the app links it.
file(GLOB_RECURSE SPECULUM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/speculum/*.cpp)
list(FILTER SPECULUM_SOURCES EXCLUDE REGEX ".*/speculum/app/.*")
# core/distributed.h: the MPI implementation with SPECULUM_MPI, the one-rank one without.
if(SPECULUM_MPI)
  list(FILTER SPECULUM_SOURCES EXCLUDE REGEX ".*/speculum/core/distributed_serial\\.cpp$")
else()
  list(FILTER SPECULUM_SOURCES EXCLUDE REGEX ".*/speculum/core/distributed_mpi\\.cpp$")
endif()

add_library(speculum_core STATIC ${SPECULUM_SOURCES})
target_include_directories(speculum_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(speculum_core PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_link_libraries(speculum_core
  PUBLIC fmt::fmt TBB::tbb Threads::Threads
  PRIVATE embree OpenEXR::OpenEXR pugixml::pugixml tinyobjloader::tinyobjloader
          ZLIB::ZLIB PNG::PNG PkgConfig::STB)
if(SPECULUM_MPI)
  target_link_libraries(speculum_core PRIVATE MPI::MPI_CXX)
endif()

file(GLOB SPECULUM_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/speculum/app/*.cpp)
add_executable(speculum ${SPECULUM_APP_SOURCES})
target_compile_options(speculum PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_link_libraries(speculum PRIVATE speculum_core CLI11::CLI11)
