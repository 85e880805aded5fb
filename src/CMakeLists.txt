# The core library holds everything but the command line; the app links it.
file(GLOB_RECURSE SPECULUM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/speculum/*.cpp)
list(FILTER SPECULUM_SOURCES EXCLUDE REGEX ".*/speculum/app/.*")

add_library(speculum_core STATIC ${SPECULUM_SOURCES})
target_include_directories(speculum_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(speculum_core PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_link_libraries(speculum_core
  PUBLIC fmt::fmt TBB::tbb Threads::Threads
  PRIVATE embree OpenEXR::OpenEXR pugixml::pugixml tinyobjloader::tinyobjloader
          ZLIB::ZLIB PNG::PNG PkgConfig::STB)

file(GLOB SPECULUM_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/speculum/app/*.cpp)
add_executable(speculum ${SPECULUM_APP_SOURCES})
target_compile_options(speculum PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_link_libraries(speculum PRIVATE speculum_core CLI11::CLI11)
