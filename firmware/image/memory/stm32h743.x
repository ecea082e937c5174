/* STM32H743-class Cortex-M7: 2 MB flash, 512 KB RAM (the AXI SRAM's size).
 * Placed at the addresses of QEMU's mps2-an500 (code SSRAM at 0x0, data SSRAM at 0x2000_0000);
 * on the real part FLASH starts at 0x0800_0000 and the 512 KB AXI SRAM at 0x2400_0000 — a port
 * changes the two ORIGINs, not the sizes the audit checks against. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 2048K
  RAM   : ORIGIN = 0x20000000, LENGTH = 512K
}
