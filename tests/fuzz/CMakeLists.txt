# Each *_fuzz.cpp defines LLVMFuzzerTestOneInput. With ISOSPLINE_FUZZ (clang) it becomes a
# libFuzzer binary; otherwise a replay binary that runs the seed corpus as a ctest test.
file(GLOB ISOSPLINE_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
# The scene parser needs only these scene sources beyond the core sources below (no volume
# readers or generators: loadSceneVolume is scene_volume.cpp, not compiled here).
set(ISOSPLINE_FUZZ_EXTRA_SOURCES_scene_fuzz
  ${PROJECT_SOURCE_DIR}/src/scene/scene_io.cpp
  ${PROJECT_SOURCE_DIR}/src/scene/scene_checks.cpp
  ${PROJECT_SOURCE_DIR}/src/scene/scene_desc.cpp
  ${PROJECT_SOURCE_DIR}/src/scene/json_format.cpp)
# Seeds of dicom_structure_fuzz are minimal files of each encoding (implicit VR with nested
# sequences, explicit VR native and encapsulated, ACR-NEMA), written like tests/volume/dicom_structure_test.cpp builds them.
# Seeds of nifti_header_fuzz and metaimage_header_fuzz were written with the builders of
# tests/volume/hostile_corpus.py (nifti1, nifti2, mhd).
# The parsers the fuzzers reach, compiled straight in so the fuzz build needs no other library.
set(ISOSPLINE_FUZZ_CORE_SOURCES
  ${PROJECT_SOURCE_DIR}/src/core/error.cpp
  ${PROJECT_SOURCE_DIR}/src/core/check.cpp
  ${PROJECT_SOURCE_DIR}/src/core/min_max.cpp
  ${PROJECT_SOURCE_DIR}/src/volume/volume.cpp
  ${PROJECT_SOURCE_DIR}/src/core/atomic_file.cpp
  ${PROJECT_SOURCE_DIR}/src/volume/input_checks.cpp
  ${PROJECT_SOURCE_DIR}/src/volume/nifti_header.cpp
  ${PROJECT_SOURCE_DIR}/src/volume/dicom_structure.cpp
  ${PROJECT_SOURCE_DIR}/src/volume/metaimage_header.cpp
  ${PROJECT_SOURCE_DIR}/src/volume/nrrd.cpp
  ${PROJECT_SOURCE_DIR}/src/volume/sample_codec.cpp)
foreach(src ${ISOSPLINE_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  if(ISOSPLINE_FUZZ)
    add_executable(${name} ${src} ${ISOSPLINE_FUZZ_CORE_SOURCES} ${ISOSPLINE_FUZZ_EXTRA_SOURCES_${name}})
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/include)
    target_compile_options(${name} PRIVATE -g -fsanitize=fuzzer,address,undefined)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_libraries(${name} PRIVATE ZLIB::ZLIB TBB::tbb nlohmann_json::nlohmann_json fmt::fmt)
  else()
    add_executable(${name}_replay ${src} ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
    target_link_libraries(${name}_replay PRIVATE isospline_core isospline_warnings)
    add_test(NAME fuzz_replay_${name}
             COMMAND ${name}_replay ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  endif()
endforeach()
