# Protocol generators: the DBC, the docs table and the layout JSON (gen_protocol), and the
# golden vectors (gen_golden), each checked by a ctest against the committed files.
add_library(pinarray_layout_table INTERFACE)
target_include_directories(pinarray_layout_table INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pinarray_layout_table INTERFACE pinarray::core)

find_package(nlohmann_json 3 REQUIRED)

add_executable(gen_protocol gen_protocol.cpp)
target_link_libraries(gen_protocol PRIVATE pinarray_layout_table nlohmann_json::nlohmann_json)
target_compile_options(gen_protocol PRIVATE ${PINARRAY_WARNINGS})

add_executable(gen_golden gen_golden.cpp)
target_link_libraries(gen_golden PRIVATE pinarray_layout_table nlohmann_json::nlohmann_json)
target_compile_options(gen_golden PRIVATE ${PINARRAY_WARNINGS})

# The repository root, from here (not CMAKE_SOURCE_DIR: this folder may be built standalone).
get_filename_component(repo ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
set(PINARRAY_DBC ${repo}/docs/pinarray.dbc)
set(PINARRAY_PROTOCOL_MD ${repo}/docs/protocol.md)
set(PINARRAY_LAYOUT_JSON ${repo}/python/pinarray_proto/layout.json)
set(PINARRAY_GOLDEN_JSON ${repo}/tests/golden/vectors.json
    CACHE INTERNAL "golden frame vectors (committed)")
set(gen_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(PINARRAY_DBC_ALL_NODES ${gen_dir}/pinarray-all-nodes.dbc CACHE INTERNAL "DBC with every node id (built)")

# Rewrite the committed files from the header (then review and commit the diff).
add_custom_target(regen-protocol
  COMMAND gen_protocol --dbc ${PINARRAY_DBC} --layout ${PINARRAY_LAYOUT_JSON}
          --md-in ${PINARRAY_PROTOCOL_MD} --md-out ${PINARRAY_PROTOCOL_MD}
  DEPENDS gen_protocol
  COMMENT "Rewriting docs/pinarray.dbc, docs/protocol.md table, python/pinarray_proto/layout.json")
# Separate on purpose: the vectors are the contract the firmware tests hold the modules to.
add_custom_target(regen-golden
  COMMAND gen_golden --out ${PINARRAY_GOLDEN_JSON}
  DEPENDS gen_golden
  COMMENT "Rewriting tests/golden/vectors.json")

# A DBC with every node's identifiers (SavvyCAN matches identifiers exactly); built, not committed.
add_custom_command(OUTPUT ${gen_dir}/pinarray-all-nodes.dbc
  COMMAND ${CMAKE_COMMAND} -E make_directory ${gen_dir}
  COMMAND gen_protocol --dbc-all-nodes ${gen_dir}/pinarray-all-nodes.dbc
  DEPENDS gen_protocol COMMENT "pinarray-all-nodes.dbc")
add_custom_target(pinarray_dbc_all_nodes ALL DEPENDS ${gen_dir}/pinarray-all-nodes.dbc)
install(FILES ${PINARRAY_DBC} ${gen_dir}/pinarray-all-nodes.dbc
        DESTINATION ${CMAKE_INSTALL_DATADIR}/pinarray)

add_test(NAME protocol_generated_up_to_date
  COMMAND ${CMAKE_COMMAND} -DGEN=$<TARGET_FILE:gen_protocol> -DOUT=${gen_dir}/check
          -DDBC=${PINARRAY_DBC} -DMD=${PINARRAY_PROTOCOL_MD} -DLAYOUT=${PINARRAY_LAYOUT_JSON}
          -DFIX=regen-protocol -P ${CMAKE_CURRENT_SOURCE_DIR}/check_generated.cmake)
add_test(NAME golden_vectors_up_to_date
  COMMAND ${CMAKE_COMMAND} -DGEN=$<TARGET_FILE:gen_golden> -DOUT=${gen_dir}/check-golden
          -DGOLDEN=${PINARRAY_GOLDEN_JSON} -DFIX=regen-golden
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_generated.cmake)
