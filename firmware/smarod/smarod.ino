// smarod firmware for the Arduino Uno (ATmega328P): 3x HX711 load cells, 3x PWM spring
// heaters, a pump, a framed serial protocol and its own safety limits.
// The code lives in src/ (the Arduino IDE compiles it with the sketch); `make -C firmware`
// builds the same sources with avr-gcc. Do not use Serial here: the firmware owns the UART.
#include "src/app.h"
#include "src/board.h"

static smarod::App app;

void setup() {
    smarod::board_init();
    smarod::app_init(app);
}

void loop() { smarod::app_poll(app); }
