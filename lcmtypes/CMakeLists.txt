# LCM message types (package pinarray): C++ headers and Python modules made by lcm-gen.
find_program(LCM_GEN lcm-gen REQUIRED)
file(GLOB PINARRAY_LCM_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.lcm)

set(GEN_CPP ${CMAKE_CURRENT_BINARY_DIR}/cpp)
set(GEN_PY ${CMAKE_CURRENT_BINARY_DIR}/python)
set(cpp_out "")
set(py_out ${GEN_PY}/pinarray/__init__.py)
foreach(f ${PINARRAY_LCM_FILES})
  get_filename_component(base ${f} NAME_WE)
  string(REGEX REPLACE "^pinarray_" "" type ${base})
  list(APPEND cpp_out ${GEN_CPP}/pinarray/${type}.hpp)
  list(APPEND py_out ${GEN_PY}/pinarray/${type}.py)
endforeach()

add_custom_command(
  OUTPUT ${cpp_out} ${py_out}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${GEN_CPP} ${GEN_PY}
  COMMAND ${LCM_GEN} --cpp --cpp-std c++11 --cpp-hpath ${GEN_CPP} ${PINARRAY_LCM_FILES}
  COMMAND ${LCM_GEN} --python --ppath ${GEN_PY} ${PINARRAY_LCM_FILES}
  DEPENDS ${PINARRAY_LCM_FILES}
  COMMENT "lcm-gen: pinarray types (C++, Python)")
add_custom_target(pinarray_lcmtypes_gen ALL DEPENDS ${cpp_out} ${py_out})

add_library(pinarray_lcmtypes INTERFACE)
add_dependencies(pinarray_lcmtypes pinarray_lcmtypes_gen)
# SYSTEM: generated code is not held to our warnings.
target_include_directories(pinarray_lcmtypes SYSTEM INTERFACE $<BUILD_INTERFACE:${GEN_CPP}>
                                                             $<INSTALL_INTERFACE:include>)
target_link_libraries(pinarray_lcmtypes INTERFACE PkgConfig::LCM)
set(PINARRAY_LCM_PYTHONPATH ${GEN_PY} CACHE INTERNAL "generated Python LCM types")

# Java, where liblcm-java is installed.
find_file(LCM_JAR lcm.jar PATHS /usr/share/java NO_DEFAULT_PATH)
find_package(Java COMPONENTS Development QUIET)
if(LCM_JAR AND Java_FOUND)
  include(UseJava)
  set(GEN_JAVA ${CMAKE_CURRENT_BINARY_DIR}/java)
  execute_process(COMMAND ${CMAKE_COMMAND} -E make_directory ${GEN_JAVA})
  set(java_out "")
  foreach(f ${PINARRAY_LCM_FILES})
    get_filename_component(base ${f} NAME_WE)
    string(REGEX REPLACE "^pinarray_" "" type ${base})
    list(APPEND java_out ${GEN_JAVA}/pinarray/${type}.java)
  endforeach()
  add_custom_command(OUTPUT ${java_out}
    COMMAND ${LCM_GEN} --java --jpath ${GEN_JAVA} ${PINARRAY_LCM_FILES}
    DEPENDS ${PINARRAY_LCM_FILES} COMMENT "lcm-gen: pinarray types (Java)")
  add_jar(pinarray_lcmtypes_java SOURCES ${java_out} INCLUDE_JARS ${LCM_JAR} OUTPUT_NAME pinarray-lcmtypes)
  install_jar(pinarray_lcmtypes_java DESTINATION ${CMAKE_INSTALL_DATADIR}/java)
endif()

install(DIRECTORY ${GEN_CPP}/pinarray DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${GEN_PY}/pinarray DESTINATION ${CMAKE_INSTALL_LIBDIR}/pinarray/python)
install(FILES ${PINARRAY_LCM_FILES} DESTINATION ${CMAKE_INSTALL_DATADIR}/pinarray/lcmtypes)
