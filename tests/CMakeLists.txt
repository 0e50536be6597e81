# One executable per tests/test_*.cpp, sharing one doctest main; each is one CTest test.
find_path(DOCTEST_INCLUDE doctest/doctest.h REQUIRED)
add_library(dd_test_main OBJECT test_main.cpp)
target_include_directories(dd_test_main PUBLIC ${DOCTEST_INCLUDE} ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dd_test_main PUBLIC ddcore)

file(GLOB DD_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
list(REMOVE_ITEM DD_TEST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp)
foreach(src ${DD_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE dd_test_main ddcore)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(${name} PROPERTIES ENVIRONMENT
    "DD_TEST_DATA=${CMAKE_CURRENT_SOURCE_DIR}/data;DD_BIN_DIR=${CMAKE_BINARY_DIR}/bin;DD_BUILD_DIR=${CMAKE_BINARY_DIR}")
endforeach()
