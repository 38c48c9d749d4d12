# The fuzz targets' seed corpora replayed in the gcc builds (release and sanitizer).
# One executable per target: each target defines LLVMFuzzerTestOneInput.
function(hexapod_fuzz_corpus_test target)
  hexapod_add_test(fuzz_${target}_corpus_test
    SOURCES ${PROJECT_SOURCE_DIR}/fuzz/${target}_fuzz.cpp ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/corpus_replay_test.cpp
    LIBS ${ARGN})
  target_include_directories(fuzz_${target}_corpus_test PRIVATE ${PROJECT_SOURCE_DIR}/fuzz)
  target_compile_definitions(fuzz_${target}_corpus_test PRIVATE HEXAPOD_FUZZ_TARGET="${target}" HEXAPOD_FUZZ_SUITE=FuzzCorpus_${target})
endfunction()

hexapod_fuzz_corpus_test(json_request hexapod_protocol)
hexapod_fuzz_corpus_test(text_console hexapod_protocol)
hexapod_fuzz_corpus_test(galil_reply hexapod_protocol_galil)
hexapod_fuzz_corpus_test(hexapod_config hexapod_config)
hexapod_fuzz_corpus_test(galil_emulator hexapod_sim)
