# Lucent native engine: a core static library (no Python), optional I/O and GPU libraries, the
# pybind11 module lucent_native, and one GoogleTest binary.
cmake_minimum_required(VERSION 3.18)
project(lucent_native LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
# Default symbol visibility: OpenVDB 10's grid registry crashes when its templates are instantiated
# with -fvisibility=hidden. pybind11_add_module still hides the module's own symbols.

option(LUCENT_TESTS "Build the GoogleTest binary" ON)
option(LUCENT_FPE_TESTS "Trap floating-point errors in the C++ tests" ON)

# Blender 3.4 uses the system Python 3.11; never the one first on PATH.
set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Blender's Python")
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
find_package(OpenMP REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)

set(LUCENT_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)

# Core: voxelization, lights, RSM, shortest paths, radiance, bake. No Python, no I/O libraries.
file(GLOB LUCENT_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(lucent_core STATIC ${LUCENT_CORE_SOURCES})
target_include_directories(lucent_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lucent_core PUBLIC OpenMP::OpenMP_CXX glm::glm)
target_compile_options(lucent_core PRIVATE -Wall -Wextra -march=x86-64-v2)

# Third-party file formats, each behind small functions of its own (native/src/io).
file(GLOB LUCENT_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/io/*.cpp)
add_library(lucent_io STATIC ${LUCENT_IO_SOURCES})
target_include_directories(lucent_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lucent_io PUBLIC lucent_core PRIVATE OpenEXR::OpenEXR OpenVDB::openvdb)

# GLSL compute backend in a headless EGL context of its own (native/src/gpu, shaders/).
file(GLOB LUCENT_GPU_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/gpu/*.cpp)
file(GLOB LUCENT_SHADERS CONFIGURE_DEPENDS ${LUCENT_ROOT}/shaders/*.glsl ${LUCENT_ROOT}/shaders/*.comp
     ${LUCENT_ROOT}/shaders/*.h)
set(LUCENT_SHADER_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/lucent_shaders.inc)
add_custom_command(
  OUTPUT ${LUCENT_SHADER_HEADER}
  COMMAND ${CMAKE_COMMAND} -DOUT=${LUCENT_SHADER_HEADER} -DSHADER_DIR=${LUCENT_ROOT}/shaders
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_shaders.cmake
  DEPENDS ${LUCENT_SHADERS} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_shaders.cmake
  COMMENT "Embedding GLSL shaders")
add_library(lucent_gpu STATIC ${LUCENT_GPU_SOURCES} ${LUCENT_SHADER_HEADER})
target_include_directories(lucent_gpu PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                           PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated ${LUCENT_ROOT}/shaders)
target_link_libraries(lucent_gpu PUBLIC lucent_core PRIVATE OpenGL::EGL OpenGL::OpenGL)

# The engine's entry points that pick a backend (engine.h): the one library that sees core and GPU.
add_library(lucent_engine STATIC ${CMAKE_CURRENT_SOURCE_DIR}/src/engine/engine.cpp)
target_link_libraries(lucent_engine PUBLIC lucent_core lucent_gpu)
target_compile_options(lucent_engine PRIVATE -Wall -Wextra)

# The Python module: bindings by area (bindings/bind_*.cpp) over shared conversions (convert.cpp).
file(GLOB LUCENT_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp)
pybind11_add_module(lucent_native ${LUCENT_BINDING_SOURCES})
target_link_libraries(lucent_native PRIVATE lucent_engine lucent_io)

if(LUCENT_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  file(GLOB LUCENT_TEST_SOURCES CONFIGURE_DEPENDS ${LUCENT_ROOT}/tests/native/*.cpp)
  add_executable(lucent_tests ${LUCENT_TEST_SOURCES})
  target_link_libraries(lucent_tests PRIVATE lucent_engine lucent_io GTest::gtest GTest::gtest_main
                        OpenEXR::OpenEXR OpenVDB::openvdb)
  # The real meshes the tests read ship with the repository, xz-compressed (tests/data/meshes); they
  # are unpacked into the build tree, so a fresh clone needs nothing beside it.
  find_program(XZ_EXECUTABLE xz REQUIRED)
  file(GLOB LUCENT_TEST_MESHES_XZ CONFIGURE_DEPENDS ${LUCENT_ROOT}/tests/data/meshes/*.ply.xz)
  set(LUCENT_TEST_MESH_DIR ${CMAKE_CURRENT_BINARY_DIR}/test_meshes)
  set(LUCENT_TEST_MESHES)
  foreach(packed ${LUCENT_TEST_MESHES_XZ})
    get_filename_component(name ${packed} NAME_WLE)
    add_custom_command(OUTPUT ${LUCENT_TEST_MESH_DIR}/${name}
                       COMMAND ${CMAKE_COMMAND} -E make_directory ${LUCENT_TEST_MESH_DIR}
                       COMMAND ${XZ_EXECUTABLE} -dc ${packed} > ${LUCENT_TEST_MESH_DIR}/${name}
                       DEPENDS ${packed} COMMENT "Unpacking test mesh ${name}")
    list(APPEND LUCENT_TEST_MESHES ${LUCENT_TEST_MESH_DIR}/${name})
  endforeach()
  add_custom_target(lucent_test_meshes ALL DEPENDS ${LUCENT_TEST_MESHES})
  add_dependencies(lucent_tests lucent_test_meshes)
  target_compile_definitions(lucent_tests PRIVATE LUCENT_MESH_DIR="${LUCENT_TEST_MESH_DIR}"
                             $<$<BOOL:${LUCENT_FPE_TESTS}>:LUCENT_FPE_TESTS>)
  include(GoogleTest)
  gtest_discover_tests(lucent_tests DISCOVERY_TIMEOUT 60)
endif()
