cmake_minimum_required(VERSION 3.16)
project(cavla_core VERSION 0.1.0 LANGUAGES CXX)

find_package(cavla_common REQUIRED)
find_package(cavla_depth REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

# Narratives need no libtorch; they are compiled without the precompiled header.
cavla_add_library(cavla_core src/narrative.cpp src/llm.cpp)
target_link_libraries(cavla_core PUBLIC cavla_common::cavla_common Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE yaml-cpp PkgConfig::HTTPLIB)

include(CTest)
if(BUILD_TESTING)
  cavla_add_tests(cavla_core_narrative_tests LINK cavla_core PkgConfig::HTTPLIB SOURCES test/test_narrative.cpp)
endif()

cavla_install_library(cavla_core DEPENDENCIES cavla_common cavla_depth Eigen3 nlohmann_json)
