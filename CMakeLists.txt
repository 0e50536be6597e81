cmake_minimum_required(VERSION 3.18)
project(drivingdepth_cpp VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_C_STANDARD 99)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DD_TESTS "Build the tests" ON)
option(DD_TEST_TOOL_DEPS "Building a test also builds the tools it runs" ON)
option(DD_NATIVE "Tune for this machine only (the default binary runs on any x86-64)" OFF)
option(DD_SANITIZE "Build with AddressSanitizer + UBSan" OFF)
option(DD_CUDA "Build the CUDA backend (needs the CUDA toolkit: nvcc, cuBLAS)" OFF)

find_package(OpenMP REQUIRED)

# Host-compiler flags only: nvcc rejects them (CUDA sources get their own flags below).
set(DD_HOST_LANG "$<COMPILE_LANGUAGE:C,CXX>")
add_compile_options("$<${DD_HOST_LANG}:-Wall;-Wextra>")
if(DD_SANITIZE)
  add_compile_options("$<${DD_HOST_LANG}:-fsanitize=address,undefined;-fno-omit-frame-pointer>")
  add_link_options(-fsanitize=address,undefined)
endif()
if(DD_NATIVE)
  add_compile_options("$<${DD_HOST_LANG}:-march=native>")
endif()

if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(DD_ARCH x86)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
  set(DD_ARCH arm64)
else()
  set(DD_ARCH generic)
endif()

# ---- ddcore: tensor runtime, model, pipeline, C API -------------------------------------
# Per-ISA kernels live in files named *_avx2.cpp, *_avx512.cpp, *_neon.cpp; only those files
# get the ISA flags, and the dispatcher picks one at run time, so one binary runs everywhere.
file(GLOB_RECURSE DD_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/ddcore/*.cpp)
# The CUDA backend (ddcore/tensor/cuda/) is compiled only with DD_CUDA (below).
list(FILTER DD_CORE_SOURCES EXCLUDE REGEX "/ddcore/tensor/cuda/")
set(DD_CORE_BUILD_SOURCES)
foreach(src ${DD_CORE_SOURCES})
  if(src MATCHES "_avx2\\.cpp$")
    if(DD_ARCH STREQUAL "x86")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma;-mf16c")
      list(APPEND DD_CORE_BUILD_SOURCES ${src})
    endif()
  elseif(src MATCHES "_avx512\\.cpp$")
    if(DD_ARCH STREQUAL "x86")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS
        "-mavx512f;-mavx512bw;-mavx512vl;-mavx512dq;-mavx2;-mfma;-mf16c")
      list(APPEND DD_CORE_BUILD_SOURCES ${src})
    endif()
  elseif(src MATCHES "_neon\\.cpp$")
    if(DD_ARCH STREQUAL "arm64")
      list(APPEND DD_CORE_BUILD_SOURCES ${src})
    endif()
  else()
    list(APPEND DD_CORE_BUILD_SOURCES ${src})
  endif()
endforeach()

# The int8 GEMM's VNNI kernel (vpdpbusd) alone gets AVX-512 VNNI, and the bf16 matmul kernel
# (vdpbf16ps) alone AVX512_BF16: the dispatcher runs each only where cpuid reports the
# extension, and no other file may let the compiler emit those instructions.
foreach(src ${DD_CORE_BUILD_SOURCES})
  if(src MATCHES "/qgemm_avx512\\.cpp$")
    set_property(SOURCE ${src} APPEND PROPERTY COMPILE_OPTIONS -mavx512vnni)
  elseif(src MATCHES "/matmul_bf16_avx512\\.cpp$")
    set_property(SOURCE ${src} APPEND PROPERTY COMPILE_OPTIONS -mavx512bf16)
  endif()
endforeach()

# The K-quant dequantizers, scalar and SIMD, must round alike (byte-exact tests): no fused
# multiply-subtract on either side, whatever the target's FMA.
foreach(src ${DD_CORE_BUILD_SOURCES})
  if(src MATCHES "/(quant_k|dequant_k_[a-z0-9]+)\\.cpp$")
    set_property(SOURCE ${src} APPEND PROPERTY COMPILE_OPTIONS -ffp-contract=off)
  endif()
endforeach()

# stb_image 2.27 (compiled into image_io.cpp) sums a hostile JPEG's DC differences in int
# without the overflow checks of later releases: -fwrapv makes that wrap-around defined (what
# the hardware does), so the optimiser may not assume it away. scripts/fuzz.sh does the same.
set_property(SOURCE ${CMAKE_SOURCE_DIR}/ddcore/pipeline/image_io.cpp APPEND PROPERTY COMPILE_OPTIONS -fwrapv)

# Compiled once; linked into the static library (tools, tests) and the shared library (C API
# users). Everything is hidden except what dd.h marks DD_API, and the shared library's version
# script exports nothing but dd_* on top of that.
add_library(ddcore_objects OBJECT ${DD_CORE_BUILD_SOURCES})
target_include_directories(ddcore_objects PUBLIC
  $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/ddcore> $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/ddcore/include>)
target_link_libraries(ddcore_objects PUBLIC OpenMP::OpenMP_CXX)
if(DD_CUDA)
  # Fat binary: machine code for Ampere, Ada and Hopper plus PTX the driver can JIT for newer
  # cards, so "no kernel image" cannot happen on common GPUs.
  include(CheckLanguage)
  check_language(CUDA)
  if(NOT CMAKE_CUDA_COMPILER)
    message(FATAL_ERROR "DD_CUDA=ON but no CUDA compiler (nvcc) was found; install the CUDA toolkit or pass -DDD_CUDA=OFF")
  endif()
  if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
    set(CMAKE_CUDA_ARCHITECTURES "80-real;86-real;89-real;90-real;90-virtual")
  endif()
  set(CMAKE_CUDA_STANDARD 17)
  set(CMAKE_CUDA_STANDARD_REQUIRED ON)
  enable_language(CUDA)
  find_package(CUDAToolkit REQUIRED)
  file(GLOB DD_CUDA_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/ddcore/tensor/cuda/*.cu)
  target_sources(ddcore_objects PRIVATE ${DD_CUDA_SOURCES})
  set_target_properties(ddcore_objects PROPERTIES CUDA_VISIBILITY_PRESET hidden
    CUDA_ARCHITECTURES "${CMAKE_CUDA_ARCHITECTURES}")
  target_compile_options(ddcore_objects PRIVATE "$<$<COMPILE_LANGUAGE:CUDA>:-Xcompiler=-Wall,-Wextra>")
  target_compile_definitions(ddcore_objects PUBLIC DD_WITH_CUDA=1)
  target_link_libraries(ddcore_objects PUBLIC CUDA::cublas CUDA::cublasLt CUDA::cudart)
endif()
set_target_properties(ddcore_objects PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
if(DD_ARCH STREQUAL "x86")
  target_compile_definitions(ddcore_objects PUBLIC DD_ARCH_X86=1)
elseif(DD_ARCH STREQUAL "arm64")
  target_compile_definitions(ddcore_objects PUBLIC DD_ARCH_ARM64=1)
endif()

add_library(ddcore STATIC $<TARGET_OBJECTS:ddcore_objects>)
target_link_libraries(ddcore PUBLIC ddcore_objects)

add_library(ddcore_shared SHARED $<TARGET_OBJECTS:ddcore_objects>)
set_target_properties(ddcore_shared PROPERTIES OUTPUT_NAME ddcore VERSION ${PROJECT_VERSION} SOVERSION 0
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
target_link_libraries(ddcore_shared PRIVATE OpenMP::OpenMP_CXX)
if(DD_CUDA)
  target_link_libraries(ddcore_shared PRIVATE CUDA::cublas CUDA::cublasLt CUDA::cudart)
endif()
target_link_options(ddcore_shared PRIVATE -Wl,--version-script=${CMAKE_SOURCE_DIR}/ddcore/api/exports.map -Wl,--no-undefined)
target_include_directories(ddcore_shared INTERFACE $<INSTALL_INTERFACE:include>)

# ---- install: headers, libraries, pkg-config, CMake package ----------------------------
include(GNUInstallDirs)
install(FILES ${CMAKE_SOURCE_DIR}/ddcore/include/dd.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set_target_properties(ddcore PROPERTIES OUTPUT_NAME ddcore ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
install(TARGETS ddcore_shared EXPORT ddcoreTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(FILES $<TARGET_FILE:ddcore> DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(EXPORT ddcoreTargets NAMESPACE ddcore:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ddcore)
configure_file(${CMAKE_SOURCE_DIR}/ddcore/api/ddcore.pc.in ${CMAKE_BINARY_DIR}/ddcore.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/ddcore.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
include(CMakePackageConfigHelpers)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/ddcoreConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_SOURCE_DIR}/ddcore/api/ddcoreConfig.cmake ${CMAKE_BINARY_DIR}/ddcoreConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ddcore)

# ---- tools -------------------------------------------------------------------------------
# Converter logic shared by dd-convert and dd-quantize (and their tests).
file(GLOB DD_CONVERT_COMMON CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/convert/common/*.cpp)
if(DD_CONVERT_COMMON)
  add_library(ddconvert STATIC ${DD_CONVERT_COMMON})
  target_include_directories(ddconvert PUBLIC ${CMAKE_SOURCE_DIR}/convert/common)
  target_link_libraries(ddconvert PUBLIC ddcore)
endif()
# Command-line parsing shared by every dd-* tool.
add_library(ddtools STATIC ${CMAKE_SOURCE_DIR}/examples/common/cli_args.cpp)
target_include_directories(ddtools PUBLIC ${CMAKE_SOURCE_DIR}/examples/common)
target_link_libraries(ddtools PUBLIC ddcore)
file(GLOB DD_TOOL_DIRS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/examples/dd-* ${CMAKE_SOURCE_DIR}/convert/dd-*)
foreach(dir ${DD_TOOL_DIRS})
  file(GLOB tool_sources CONFIGURE_DEPENDS ${dir}/*.cpp)
  if(IS_DIRECTORY ${dir} AND tool_sources)
    get_filename_component(tool ${dir} NAME)
    add_executable(${tool} ${tool_sources})
    list(APPEND DD_TOOL_TARGETS ${tool})
    target_link_libraries(${tool} PRIVATE ddcore ddtools)
    if(TARGET ddconvert)  # converter library: dd-convert, dd-quantize, dd-parity
      target_link_libraries(${tool} PRIVATE ddconvert)
    endif()
    set_target_properties(${tool} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
  endif()
endforeach()

# The demo clip for `make run` (scripts/run-demo.sh): generated, not committed, so it always
# matches dd-synth. Ground truth also at 70x42, the bundled tiny model's input size (for dd-eval).
if(TARGET dd-synth)
  set(DD_DEMO_DIR ${CMAKE_BINARY_DIR}/demo)
  add_custom_command(
    OUTPUT ${DD_DEMO_DIR}/clip.json
    COMMAND dd-synth --out ${DD_DEMO_DIR} --seed 1 --gt-size 70x42 --quiet
    DEPENDS dd-synth
    COMMENT "dd-synth -> ${DD_DEMO_DIR}/clip.json"
    VERBATIM)
  add_custom_target(dd_demo ALL DEPENDS ${DD_DEMO_DIR}/clip.json)
endif()

# ---- the C embedding example, on the shared library -------------------------------------
find_path(STB_INCLUDE stb/stb_image.h REQUIRED)
add_executable(c-embed ${CMAKE_SOURCE_DIR}/examples/c-embed/c_embed.c)
target_include_directories(c-embed PRIVATE ${CMAKE_SOURCE_DIR}/ddcore/include ${STB_INCLUDE})
target_compile_options(c-embed PRIVATE -std=c99 -Wall -Wextra)
target_link_libraries(c-embed PRIVATE ddcore_shared m)
set_target_properties(c-embed PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# ---- tests -------------------------------------------------------------------------------
list(APPEND DD_TOOL_TARGETS c-embed)
if(DD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
