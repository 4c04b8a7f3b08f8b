/* QEMU's mps2-an386 (hw/arm/mps2.c, the AN385/AN386 map):
 *   0x0000_0000  4 MiB  ZBT SSRAM1  (code; QEMU loads the ELF here, vector table at 0)
 *   0x2000_0000  4 MiB  ZBT SSRAM2&3 (data, bss, stack)
 *   0x2100_0000 16 MiB  PSRAM (unused here)
 * On the board SSRAM1 holds the program image the way flash would, so it is FLASH below:
 * the weight blob lives there as read-only data, read zero-copy. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
