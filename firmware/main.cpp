// Entry point of the plain avr-gcc build (the Arduino IDE uses smarod/smarod.ino instead).
#include "smarod/src/app.h"
#include "smarod/src/board.h"

static smarod::App app;

int main() {
    smarod::board_init();
    smarod::app_init(app);
    for (;;) {
        smarod::app_poll(app);
    }
}
