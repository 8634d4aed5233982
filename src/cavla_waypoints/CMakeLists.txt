cmake_minimum_required(VERSION 3.16)
project(cavla_waypoints VERSION 0.1.0 LANGUAGES CXX)

find_package(cavla_common REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(orocos_kdl REQUIRED)
find_package(urdfdom REQUIRED)
find_package(ompl REQUIRED)  # no imported target: OMPL_INCLUDE_DIRS and OMPL_LIBRARIES
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
# kdl_parser's CMake config is catkin-generated and drags ROS 1 packages; find it directly.
find_library(KDL_PARSER_LIBRARY kdl_parser REQUIRED)
find_path(KDL_PARSER_INCLUDE_DIR kdl_parser/kdl_parser.hpp REQUIRED)
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

cavla_add_library(cavla_waypoints
  src/bspline.cpp
  src/reach.cpp
  src/reference_path.cpp
  src/replay.cpp
  src/robot_model.cpp
  src/smoother.cpp
  src/validator.cpp)
# KDL, urdfdom, Ipopt and OMPL stay out of the public headers (pimpl), so they link privately.
target_include_directories(cavla_waypoints SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS} ${KDL_PARSER_INCLUDE_DIR}
  ${OMPL_INCLUDE_DIRS})
target_link_libraries(cavla_waypoints
  PUBLIC cavla_common::cavla_common Eigen3::Eigen
  PRIVATE ${orocos_kdl_LIBRARIES} ${KDL_PARSER_LIBRARY} urdfdom::urdfdom_model PkgConfig::IPOPT ${OMPL_LIBRARIES})

cavla_add_examples(cavla_waypoints 01_smooth_chunk)

include(CTest)
if(BUILD_TESTING)
  cavla_add_tests(cavla_waypoints_tests LINK cavla_waypoints
    SOURCES test/test_bspline.cpp test/test_reach.cpp test/test_replay.cpp test/test_robot_model.cpp
            test/test_smoother.cpp test/test_validator.cpp)
  # test_reach.cpp logs through OMPL's console to check where its messages go.
  target_include_directories(cavla_waypoints_tests SYSTEM PRIVATE ${OMPL_INCLUDE_DIRS})
  target_link_libraries(cavla_waypoints_tests PRIVATE ${OMPL_LIBRARIES})
endif()

cavla_install_library(cavla_waypoints DEPENDENCIES cavla_common Eigen3)
