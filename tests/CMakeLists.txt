# One executable per tests/test_*.cpp, sharing one doctest main; each is one CTest test.
find_path(DOCTEST_INCLUDE doctest/doctest.h REQUIRED)
add_library(dd_test_main OBJECT test_main.cpp)
target_include_directories(dd_test_main PUBLIC ${DOCTEST_INCLUDE} ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dd_test_main PUBLIC ddcore)

file(GLOB DD_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
# Debian's aarch64-linux-gnu-g++ 12 hits an internal compiler error vectorising reductions in
# some test loops (the reference sums); test code gains nothing from vectorisation. The library
# itself is built normally.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
  set_source_files_properties(${DD_TEST_SOURCES} PROPERTIES COMPILE_OPTIONS -fno-tree-vectorize)
endif()
list(REMOVE_ITEM DD_TEST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp)
foreach(src ${DD_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE dd_test_main ddcore ddtools)
  if(TARGET ddconvert)
    target_link_libraries(${name} PRIVATE ddconvert)
  endif()
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  # Tests drive the tools (dd-run, dd-parity, ...): building a test builds them (the arm64
  # cross-check builds only the op tests and turns this off).
  if(DD_TEST_TOOL_DEPS)
    add_dependencies(${name} ${DD_TOOL_TARGETS})
  endif()
  set_tests_properties(${name} PROPERTIES ENVIRONMENT
    "DD_TEST_DATA=${CMAKE_CURRENT_SOURCE_DIR}/data;DD_BIN_DIR=${CMAKE_BINARY_DIR}/bin;DD_BUILD_DIR=${CMAKE_BINARY_DIR}")
endforeach()

# The fixture checkpoints converted by dd-convert at build time: the small GGUFs the tests (and
# the demo) load. The tests depend on them, so `cmake --build` keeps them current.
if(TARGET dd-convert)
  set(DD_TEST_GGUF_DIR ${CMAKE_BINARY_DIR}/gguf)
  set(DD_TEST_GGUFS)
  foreach(fx drivingdepth-tiny da3-nested-tiny)
    set(out ${DD_TEST_GGUF_DIR}/${fx}-f32.gguf)
    set(src ${CMAKE_CURRENT_SOURCE_DIR}/data/${fx})
    add_custom_command(
      OUTPUT ${out}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${DD_TEST_GGUF_DIR}
      COMMAND dd-convert ${src}/model.safetensors --config ${src}/config.json --out ${out} --type f32 --quiet
      DEPENDS dd-convert ${src}/model.safetensors ${src}/config.json
      COMMENT "dd-convert ${fx} -> ${out}"
      VERBATIM)
    list(APPEND DD_TEST_GGUFS ${out})
  endforeach()
  add_custom_target(dd_test_gguf ALL DEPENDS ${DD_TEST_GGUFS})
  foreach(src ${DD_TEST_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_dependencies(${name} dd_test_gguf)
  endforeach()
endif()

# The C API from plain C99, against the shared library, with warnings as errors.
add_executable(test_c_api c/test_c_api.c)
target_include_directories(test_c_api PRIVATE ${CMAKE_SOURCE_DIR}/ddcore/include)
target_compile_options(test_c_api PRIVATE -std=c99 -pedantic -Wall -Wextra -Werror)
target_link_libraries(test_c_api PRIVATE ddcore_shared m pthread)
set_target_properties(test_c_api PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_test(NAME test_c_api COMMAND test_c_api ${CMAKE_BINARY_DIR}/gguf/drivingdepth-tiny-f32.gguf
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
if(TARGET dd_test_gguf)
  add_dependencies(test_c_api dd_test_gguf)
endif()

# libddcore.so exports the dd_* C API and nothing else.
add_test(NAME test_exported_symbols
         COMMAND ${CMAKE_COMMAND} -DLIB=$<TARGET_FILE:ddcore_shared> -P ${CMAKE_CURRENT_SOURCE_DIR}/check_exports.cmake)

# The fuzz harnesses (tests/fuzz), built without libFuzzer under ASan + UBSan by the same
# compiler, replay their seeds and any saved corpus: a harness that stops building, or an input
# that once passed and now fails, fails here (`make fuzz` itself needs clang and runs for minutes).
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME fuzz_replay COMMAND ${CMAKE_SOURCE_DIR}/scripts/fuzz.sh --check WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  # COST: the longest test (it compiles the harnesses), so CTest starts it first.
  set_tests_properties(fuzz_replay PROPERTIES COST 1000 ENVIRONMENT
    "FUZZ_CXX=${CMAKE_CXX_COMPILER};FUZZ_OUT=${CMAKE_BINARY_DIR}/fuzz-check")
endif()
