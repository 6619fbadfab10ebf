#include "crc16.h"

namespace smarod {

// Bitwise on purpose: a 512-byte table would cost a quarter of the Uno's RAM (or flash reads
// through pgm_read_word); frames are short, so the bit loop is fast enough.
uint16_t crc16_update(uint16_t crc, const uint8_t *data, size_t len) {
    for (size_t i = 0; i < len; ++i) {
        crc ^= static_cast<uint16_t>(data[i]) << 8;
        for (uint8_t bit = 0; bit < 8; ++bit) {
            if (crc & 0x8000) {
                crc = static_cast<uint16_t>((crc << 1) ^ 0x1021);
            } else {
                crc = static_cast<uint16_t>(crc << 1);
            }
        }
    }
    return crc;
}

}  // namespace smarod
