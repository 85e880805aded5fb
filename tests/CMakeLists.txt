# One test executable per src/ folder (tests/<folder>/*.cpp), registered with ctest through
# gtest_discover_tests. Long statistical runs carry the label "long" (make test-long).
include(GoogleTest)

file(GLOB SUPPORT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cpp)
add_library(speculum_test_support STATIC ${SUPPORT_SOURCES})
target_include_directories(speculum_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(speculum_test_support PUBLIC speculum_core GTest::gtest)
target_compile_definitions(speculum_test_support PRIVATE
  SPECULUM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SPECULUM_BINARY_DIR="${PROJECT_BINARY_DIR}")

file(GLOB TEST_FOLDERS LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(folder ${TEST_FOLDERS})
  if(NOT IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${folder} OR folder STREQUAL "support" OR folder STREQUAL "data")
    continue()
  endif()
  file(GLOB_RECURSE folder_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cpp)
  if(NOT folder_sources)
    continue()
  endif()
  set(target test_${folder})
  add_executable(${target} ${folder_sources})
  target_link_libraries(${target} PRIVATE speculum_test_support GTest::gtest_main)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600
                       TEST_FILTER "-Long*" TEST_LIST ${target}_short)
  # Tests whose name contains "Long" are the long statistical runs.
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 TEST_FILTER "Long*" TEST_LIST ${target}_long
                       PROPERTIES LABELS long TIMEOUT 3600)
endforeach()

# tests/medium/test_vdb.cpp writes .vdb files with the OpenVDB API (skipped without OpenVDB).
if(TARGET test_medium AND SPECULUM_OPENVDB)
  target_link_libraries(test_medium PRIVATE OpenVDB::openvdb)
  target_compile_definitions(test_medium PRIVATE SPECULUM_TEST_OPENVDB=1)
endif()

# The command-line tests run the app binary.
if(TARGET test_app)
  add_dependencies(test_app speculum)
endif()
# The MPI tests run the app binary under mpirun (tests/mpi; skipped without SPECULUM_MPI).
if(TARGET test_mpi)
  add_dependencies(test_mpi speculum)
endif()
