/* Coverage build (coverage.cmake): gcov's arc counters (one .bss.__gcov0.*
   section per function with -fdata-sections) in one output section, so that
   emu/core/ff.cpp leaves them out of the memory it compares (the hidden
   __rtod_gcov_counters_* pair) and runtime.py can tell whether a loaded
   copy ran since its last flush (the exported rtod_gcov_counters_* pair).
   An addition to the default linker script: INSERT keeps the rest of it. */
SECTIONS
{
  .rtod_gcov_counters (NOLOAD) : ALIGN(64)
  {
    HIDDEN(__rtod_gcov_counters_start = .);
    rtod_gcov_counters_begin = .;
    *(.bss.__gcov0.*)
    HIDDEN(__rtod_gcov_counters_end = .);
    rtod_gcov_counters_finish = .;
  }
}
INSERT AFTER .bss;
