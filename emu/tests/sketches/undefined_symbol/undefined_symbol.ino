// Declares a function no source defines: the build must fail and name it.
uint16_t calibrate_sensor(uint8_t channel);
void setup() { Serial.begin(115200); Serial.println(calibrate_sensor(3)); }
void loop() {}
