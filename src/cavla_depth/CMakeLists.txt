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
# Farthest-point sampling is the branch's hot loop: -O3 vectorizes it (about 2x over -O2).
set_source_files_properties(src/processing.cpp PROPERTIES COMPILE_OPTIONS "$<$<NOT:$<CONFIG:Debug>>:-O3>")
# PCL stays out of the public headers.
target_include_directories(cavla_depth SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(cavla_depth PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(cavla_depth PUBLIC cavla_common::cavla_common Eigen3::Eigen PRIVATE ${PCL_LIBRARIES})

# The encoder: libtorch, in a target of its own with a precompiled header (a libtorch
# translation unit takes about 25 s and 1.3 GB to compile). Off in sanitizer builds.
option(CAVLA_DEPTH_ENCODER "Build the PointNet encoder (libtorch)" ON)
if(CAVLA_DEPTH_ENCODER)
  find_package(Torch REQUIRED)
  cavla_add_library(cavla_depth_encoder src/pointnet.cpp src/depth_encoder.cpp)
  target_link_libraries(cavla_depth_encoder PUBLIC cavla_depth ${TORCH_LIBRARIES})
  target_precompile_headers(cavla_depth_encoder PRIVATE <torch/torch.h>)
endif()

include(CTest)
if(BUILD_TESTING)
  cavla_add_tests(cavla_depth_tests LINK cavla_depth SOURCES test/test_backproject.cpp test/test_processing.cpp)
  if(CAVLA_DEPTH_ENCODER)
    cavla_add_tests(cavla_depth_encoder_tests LINK cavla_depth_encoder SOURCES test/test_pointnet.cpp)
    # Its own header: REUSE_FROM fails between a -fPIC library and a -fPIE executable.
    target_precompile_headers(cavla_depth_encoder_tests PRIVATE <torch/torch.h>)
  endif()
endif()

cavla_install_library(cavla_depth DEPENDENCIES cavla_common Eigen3)
if(CAVLA_DEPTH_ENCODER)
  cavla_install_library(cavla_depth_encoder DEPENDENCIES cavla_depth Torch)
endif()
