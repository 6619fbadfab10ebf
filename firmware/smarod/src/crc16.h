// CRC-16/CCITT-FALSE (also catalogued as CRC-16/IBM-3740): poly 0x1021, init 0xFFFF,
// no reflection, no final xor. Check value over ASCII "123456789" is 0x29B1.
#ifndef SMAROD_CRC16_H
#define SMAROD_CRC16_H

#include <stddef.h>
#include <stdint.h>

namespace smarod {

static const uint16_t kCrcInit = 0xFFFF;

// Feeds `len` bytes into a running CRC (start with kCrcInit).
uint16_t crc16_update(uint16_t crc, const uint8_t *data, size_t len);

// CRC of a whole buffer.
inline uint16_t crc16(const uint8_t *data, size_t len) { return crc16_update(kCrcInit, data, len); }

}  // namespace smarod

#endif
