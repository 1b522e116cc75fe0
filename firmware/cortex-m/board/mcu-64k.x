/* Budget of a 64 KiB-RAM Cortex-M4F (STM32F401RC class: 256 KiB flash, 64 KiB SRAM). Linked at
   QEMU mps2-an386's addresses (code memory at 0, SRAM at 0x20000000), whose 4 MiB each contain
   these ranges. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 64K
}
