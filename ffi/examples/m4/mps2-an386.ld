/* Linker script for plan.c + startup.c + libdrcc_ffi.a on QEMU's mps2-an386 (Cortex-M4F).
   The budget of a 128 KiB-RAM MCU, as firmware/cortex-m/board/mcu-128k.x for the Rust firmware
   of the paper configuration (STM32F405 class: 1 MiB flash, 128 KiB SRAM), linked at the
   board's addresses (code memory at 0, SRAM at 0x20000000). The example runs both
   configurations in one storage sized for the paper one. The stack grows down from the end of
   RAM; startup.c fails the run if it comes within 1 KiB of .bss. */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 1M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

ENTRY(Reset_Handler)

SECTIONS
{
  .vectors : { KEEP(*(.vectors)) } > FLASH
  .text : { *(.text .text.*) *(.rodata .rodata.*) . = ALIGN(4); } > FLASH
  .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
  .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH
  .data : ALIGN(8) { _sdata = .; *(.data .data.*) . = ALIGN(8); _edata = .; } > RAM AT > FLASH
  _sidata = LOADADDR(.data);
  .bss (NOLOAD) : ALIGN(8) { _sbss = .; *(.bss .bss.* COMMON) . = ALIGN(8); _ebss = .; } > RAM
  _stack_top = ORIGIN(RAM) + LENGTH(RAM);
  /DISCARD/ : { *(.comment) }
}
