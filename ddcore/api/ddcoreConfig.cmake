# find_package(ddcore) → imported target ddcore::ddcore_shared (alias ddcore::ddcore).
include("${CMAKE_CURRENT_LIST_DIR}/ddcoreTargets.cmake")
if(NOT TARGET ddcore::ddcore)
  add_library(ddcore::ddcore INTERFACE IMPORTED)
  set_target_properties(ddcore::ddcore PROPERTIES INTERFACE_LINK_LIBRARIES ddcore::ddcore_shared)
endif()
