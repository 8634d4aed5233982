cmake_minimum_required(VERSION 3.16)
project(cavla_sim VERSION 0.1.0 LANGUAGES CXX)

find_package(cavla_common REQUIRED)
find_package(cavla_waypoints REQUIRED)
find_package(mujoco REQUIRED)
find_package(urdfdom REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(EGL REQUIRED IMPORTED_TARGET egl)
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

cavla_add_library(cavla_sim
  src/arm_mjcf.cpp
  src/renderer.cpp
  src/evaluation.cpp
  src/expert.cpp
  src/rollout.cpp
  src/scene.cpp
  src/simulation.cpp
  src/suite.cpp)
# MuJoCo and EGL stay out of the public headers.
target_link_libraries(cavla_sim PUBLIC cavla_common::cavla_common cavla_waypoints::cavla_waypoints
  PRIVATE mujoco::mujoco PkgConfig::EGL urdfdom::urdfdom_model)

cavla_add_examples(cavla_sim 01_expert_episode)

include(CTest)
if(BUILD_TESTING)
  cavla_add_tests(cavla_sim_tests LINK cavla_sim
    SOURCES test/test_scene.cpp test/test_renderer.cpp test/test_simulation.cpp test/test_expert.cpp)
endif()

cavla_install_library(cavla_sim DEPENDENCIES cavla_common cavla_waypoints)
