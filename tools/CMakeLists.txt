# Tools: protocol generators, clients, simulator, experiments, viewer, and last the demo (the
# README main job), which uses the others.
foreach(sub protocol clients sim experiments viewer demo)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt AND NOT "tools/${sub}" IN_LIST PINARRAY_SKIP)
    add_subdirectory(${sub})
  endif()
endforeach()
