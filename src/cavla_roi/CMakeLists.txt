cmake_minimum_required(VERSION 3.16)
project(cavla_roi VERSION 0.1.0 LANGUAGES CXX)

find_package(cavla_common REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
find_package(cavla_depth REQUIRED)
find_package(cavla_waypoints REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
# PCL's config pulls VTK, whose MPI dependency breaks a C++-only project; nothing here needs VTK.
set(CMAKE_DISABLE_FIND_PACKAGE_VTK ON)
find_package(PCL REQUIRED COMPONENTS common segmentation sample_consensus kdtree search)
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

# No libtorch: masks are computed, seen and tested on their own (the pooling is in the model).
cavla_add_library(cavla_roi src/entities.cpp src/masks.cpp src/detectors.cpp src/cloud.cpp src/cloud_detector.cpp
  src/tracker.cpp)
target_link_libraries(cavla_roi PUBLIC cavla_common::cavla_common Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE cavla_depth::cavla_depth cavla_waypoints::cavla_waypoints opencv_core opencv_imgproc opencv_imgcodecs
  ${PCL_LIBRARIES})
# OpenCV and PCL stay out of the public headers.
target_include_directories(cavla_roi SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS} ${PCL_INCLUDE_DIRS})
target_compile_definitions(cavla_roi PRIVATE ${PCL_DEFINITIONS})

cavla_add_examples(cavla_roi 01_roi_from_a_point_cloud)

include(CTest)
if(BUILD_TESTING)
  find_package(cavla_sim REQUIRED)
  cavla_add_tests(cavla_roi_tests LINK cavla_roi cavla_sim::cavla_sim cavla_depth::cavla_depth cavla_waypoints::cavla_waypoints opencv_core
    opencv_imgcodecs SOURCES test/test_entities.cpp test/test_masks.cpp
    test/test_cloud_detector.cpp)
  target_include_directories(cavla_roi_tests SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
endif()

cavla_install_library(cavla_roi DEPENDENCIES cavla_common Eigen3 nlohmann_json cavla_depth cavla_waypoints)
