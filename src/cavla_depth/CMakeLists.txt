cmake_minimum_required(VERSION 3.16)
project(cavla_depth VERSION 0.1.0 LANGUAGES CXX)

find_package(cavla_common REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
# PCL's config pulls VTK, whose MPI dependency breaks a C++-only project; nothing here needs VTK.
set(CMAKE_DISABLE_FIND_PACKAGE_VTK ON)
find_package(PCL REQUIRED COMPONENTS common filters segmentation io sample_consensus kdtree search)
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

# Geometry only: no libtorch, so cavla_roi and the CLI use it without the encoder's weight.
cavla_add_library(cavla_depth
  src/backproject.cpp
  src/io.cpp
  src/processing.cpp)
# PCL stays out of the public headers.
target_include_directories(cavla_depth SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(cavla_depth PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(cavla_depth PUBLIC cavla_common::cavla_common Eigen3::Eigen PRIVATE ${PCL_LIBRARIES})

include(CTest)
if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  add_executable(cavla_depth_tests test/test_backproject.cpp test/test_processing.cpp)
  cavla_target_defaults(cavla_depth_tests)
  target_link_libraries(cavla_depth_tests PRIVATE cavla_depth GTest::gtest_main)
  target_compile_definitions(cavla_depth_tests PRIVATE
    CAVLA_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../test_data"
    CAVLA_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../configs")
  include(GoogleTest)
  gtest_discover_tests(cavla_depth_tests)
endif()

cavla_install_library(cavla_depth DEPENDENCIES cavla_common Eigen3)
