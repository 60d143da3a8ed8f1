/* The board modules' Python binding layer, out of the firmware's memory
   (linked into every board module: CMakeLists.txt, RTOD_LINK_OPTIONS).
   pybind11's statics (its internals' instances and their guards, the
   function record's type spec), the exception tables' DW.ref words and the
   binding units' own data (emu/core/module.cpp, library_api.cpp: the module
   definition, the drive table) are written by Python between loop()
   passes or once at load, never by the firmware. In one output section of
   their own, emu/core/ff.cpp leaves them out of the memory it compares
   (they were ~1 KB of the HUZZAH32's 6.5 KB and ~1.3 KB of the Romeo's
   2.3 KB, compared in every probe) and a restart does not restore them
   (esp32/restart.cpp: firmware_memory()). An addition to the default linker
   script: INSERT keeps the rest of it, and its patterns match first. */
SECTIONS
{
  rtod_binding : ALIGN(64)
  {
    HIDDEN(__rtod_binding_start = .);
    *(.data.rel.local.DW.ref.*)
    *(.data._ZZN8pybind11* .data._ZN8pybind11*)
    *(.bss._ZGVZN8pybind11* .bss._ZZN8pybind11* .bss._ZGVN8pybind11* .bss._ZN8pybind11*)
    *rtod_core_*.dir/emu/core/module.cpp.o(.data .data.rel.local .data.rel.local.* .bss .bss.*)
    *rtod_core_*.dir/emu/core/library_api.cpp.o(.data .data.rel.local .data.rel.local.* .bss .bss.*)
    HIDDEN(__rtod_binding_end = .);
  }
}
INSERT AFTER .data;
