/* Budget of a 32 KiB-RAM Cortex-M4F (STM32G431KB class: 128 KiB flash, 32 KiB SRAM). Not the
   default of any configuration; select with DRCC_FW_MEMORY=board/mcu-32k.x. Linked at QEMU
   mps2-an386's addresses (code memory at 0, SRAM at 0x20000000). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 128K
  RAM   : ORIGIN = 0x20000000, LENGTH = 32K
}
