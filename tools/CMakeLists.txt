# Tools: the demo (README main job), protocol generators, clients, simulator, experiments.
foreach(sub demo protocol clients sim experiments viewer)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt AND NOT "tools/${sub}" IN_LIST PINARRAY_SKIP)
    add_subdirectory(${sub})
  endif()
endforeach()
