# Lucent native engine: a core static library (no Python), I/O and GPU libraries, the engine library
# that picks a backend, the pybind11 module lucent_native, and one GoogleTest binary with its own
# main (tests/native/test_main.cpp: floating-point traps under LUCENT_FPE_TESTS).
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

# Build for Blender's Python (3.4 uses the system Python 3.11): the Makefile passes
# -DPython3_EXECUTABLE=/usr/bin/python3, since the python3 first on PATH may be another one.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
find_package(OpenMP REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
# OpenVDB ships a config package in newer releases; Debian's 10.0 ships only FindOpenVDB.cmake, in
# <prefix>/lib/<multiarch>/cmake/OpenVDB, which find_file looks up under the usual prefixes.
find_package(OpenVDB CONFIG QUIET)
if(NOT OpenVDB_FOUND)
  find_file(LUCENT_FIND_OPENVDB FindOpenVDB.cmake
            PATHS ${CMAKE_PREFIX_PATH} ${CMAKE_SYSTEM_PREFIX_PATH}
            PATH_SUFFIXES lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB lib/cmake/OpenVDB lib64/cmake/OpenVDB
                          share/OpenVDB/cmake
            NO_DEFAULT_PATH)
  if(NOT LUCENT_FIND_OPENVDB)
    message(FATAL_ERROR "OpenVDB not found: install libopenvdb-dev or add its prefix to CMAKE_PREFIX_PATH")
  endif()
  get_filename_component(LUCENT_OPENVDB_MODULE_DIR ${LUCENT_FIND_OPENVDB} DIRECTORY)
  list(APPEND CMAKE_MODULE_PATH ${LUCENT_OPENVDB_MODULE_DIR})
  find_package(OpenVDB REQUIRED)
endif()
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
# xxHash (libxxhash-dev), header-only (XXH_INLINE_ALL in src/digest.cpp): the add-on's input digest.
find_path(LUCENT_XXHASH_INCLUDE xxhash.h REQUIRED)

set(LUCENT_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)

# Core: voxelization, lights, RSM, shortest paths, radiance, bake. No Python, no I/O libraries.
file(GLOB LUCENT_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(lucent_core STATIC ${LUCENT_CORE_SOURCES})
target_include_directories(lucent_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(lucent_core PRIVATE ${LUCENT_XXHASH_INCLUDE})
target_link_libraries(lucent_core PUBLIC OpenMP::OpenMP_CXX glm::glm)
target_compile_options(lucent_core PRIVATE -Wall -Wextra -march=x86-64-v2)

# Third-party file formats, each behind small functions of its own (native/src/io).
file(GLOB LUCENT_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/io/*.cpp)
add_library(lucent_io STATIC ${LUCENT_IO_SOURCES})
target_include_directories(lucent_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lucent_io PUBLIC lucent_core PRIVATE OpenEXR::OpenEXR OpenVDB::openvdb)
# OpenVDB's reader runs in an executable of its own (src/io/reader/vdb_reader.cpp, issue 17), which
# lucent_io starts beside the binary it is linked into: every target that links lucent_io depends on it.
add_executable(lucent_vdb_reader ${CMAKE_CURRENT_SOURCE_DIR}/src/io/reader/vdb_reader.cpp)
target_include_directories(lucent_vdb_reader PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lucent_vdb_reader PRIVATE OpenVDB::openvdb)
target_compile_options(lucent_vdb_reader PRIVATE -Wall -Wextra)
add_dependencies(lucent_io lucent_vdb_reader)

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
  target_link_libraries(lucent_tests PRIVATE lucent_engine lucent_io GTest::gtest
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

  # Timing of the diffusion solver (bench/bench_diffusion.cpp): build/native/lucent_bench_diffusion,
  # on the repository's meshes (tests/data).
  add_executable(lucent_bench_diffusion ${LUCENT_ROOT}/bench/bench_diffusion.cpp)
  target_link_libraries(lucent_bench_diffusion PRIVATE lucent_core lucent_gpu)
  target_include_directories(lucent_bench_diffusion PRIVATE ${LUCENT_ROOT}/tests/native)
  target_compile_definitions(lucent_bench_diffusion PRIVATE LUCENT_MESH_DIR="${LUCENT_TEST_MESH_DIR}")
  add_dependencies(lucent_bench_diffusion lucent_test_meshes)

  # K sun shadow maps, separate against batched (bench/bench_rsm_batch.cpp, run by bench/bench_world.py).
  add_executable(lucent_bench_rsm_batch ${LUCENT_ROOT}/bench/bench_rsm_batch.cpp)
  target_link_libraries(lucent_bench_rsm_batch PRIVATE lucent_core)
  target_include_directories(lucent_bench_rsm_batch PRIVATE ${LUCENT_ROOT}/tests/native)
  target_compile_definitions(lucent_bench_rsm_batch PRIVATE LUCENT_MESH_DIR="${LUCENT_TEST_MESH_DIR}")
  add_dependencies(lucent_bench_rsm_batch lucent_test_meshes)

  # The voxelizer against OpenVDB's meshToVolume (bench/bench_vdb.cpp, run by bench/bench_engine.py).
  add_executable(lucent_bench_vdb ${LUCENT_ROOT}/bench/bench_vdb.cpp)
  target_link_libraries(lucent_bench_vdb PRIVATE lucent_core OpenVDB::openvdb)
  target_include_directories(lucent_bench_vdb PRIVATE ${LUCENT_ROOT}/tests/native)
  target_compile_definitions(lucent_bench_vdb PRIVATE LUCENT_MESH_DIR="${LUCENT_TEST_MESH_DIR}")
endif()


