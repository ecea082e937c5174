/* STM32F405-class Cortex-M4F: 1 MB flash, 128 KB contiguous SRAM (SRAM1 + SRAM2; the 64 KB CCM
 * is not used). Placed at the addresses of QEMU's mps2-an386; on the real part FLASH starts at
 * 0x0800_0000 and SRAM at 0x2000_0000. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
