# A few seconds of the latency harness against a real toonstaged (pose path, both filter
# modes): the test event is found in the frame it was injected in, and live mode's lookahead is
# at most 2 frames. The full measurement is scripts/latency.sh (not run by CI).
if(TARGET toonstaged AND TARGET toonstage_latency)
  add_test(NAME latency.smoke
           COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/latency.sh" --smoke --rates 120
                   --build "${PROJECT_BINARY_DIR}")
  set_tests_properties(latency.smoke PROPERTIES LABELS "network" TIMEOUT 60 RUN_SERIAL TRUE)
endif()
