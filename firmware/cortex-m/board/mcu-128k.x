/* Budget of a 128 KiB-RAM Cortex-M4F (STM32F405 / netduinoplus2 class: 1 MiB flash, 128 KiB
   main SRAM; its 64 KiB CCM is not counted). Linked at QEMU mps2-an386's addresses (code memory
   at 0, SRAM at 0x20000000), whose 4 MiB each contain these ranges. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1M
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
