cmake_minimum_required(VERSION 3.16)
project(cavla_roi VERSION 0.1.0 LANGUAGES CXX)

find_package(cavla_common REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

# No libtorch: masks are computed, seen and tested on their own (the pooling is in the model).
cavla_add_library(cavla_roi src/entities.cpp)
target_link_libraries(cavla_roi PUBLIC cavla_common::cavla_common Eigen3::Eigen nlohmann_json::nlohmann_json)

include(CTest)
if(BUILD_TESTING)
  cavla_add_tests(cavla_roi_tests LINK cavla_roi SOURCES test/test_entities.cpp)
  target_compile_definitions(cavla_roi_tests PRIVATE
    CAVLA_SHARED_BDDL_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../../shared/examples/libero_bddl")
endif()

cavla_install_library(cavla_roi DEPENDENCIES cavla_common Eigen3 nlohmann_json)
