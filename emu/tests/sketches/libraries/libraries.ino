// The libraries of the native core (emu/core/libraries) in one sketch, for
// emu/tests/test_core_libraries.py: EEPROM, Wire, SPI, SoftwareSerial,
// Servo, tone. Results are printed as name=value lines.
#include <EEPROM.h>
#include <SPI.h>
#include <Servo.h>
#include <SoftwareSerial.h>
#include <Wire.h>

SoftwareSerial soft(10, 11);   // RX 10, TX 11
Servo servo;

void setup() {
  Serial.begin(115200);
  // EEPROM: a boot counter in cell 0 (erased 0xFF counts as 0), a float at 4
  uint8_t boots = EEPROM.read(0);
  if (boots == 0xFF) boots = 0;
  EEPROM.write(0, boots + 1);
  float f = 0;
  EEPROM.get(4, f);
  EEPROM.put(4, 2.5f);
  Serial.print("boots=");
  Serial.println(boots);
  Serial.print("stored=");
  Serial.println(f);
  // Wire: a register-map device at 0x68 (read 0x75 and the next register,
  // write 0x6B), nobody at 0x50
  Wire.begin();
  Wire.beginTransmission(0x68);
  Wire.write(0x75);
  uint8_t e1 = Wire.endTransmission(false);
  uint8_t n = Wire.requestFrom(0x68, 2);
  int who = Wire.read();
  int next = Wire.read();
  Wire.beginTransmission(0x68);
  Wire.write(0x6B);
  Wire.write(0x00);
  uint8_t e2 = Wire.endTransmission();
  Wire.beginTransmission(0x50);
  uint8_t e3 = Wire.endTransmission();
  Serial.print("i2c=");
  Serial.print(e1);
  Serial.print(',');
  Serial.print(n);
  Serial.print(',');
  Serial.print(who, HEX);
  Serial.print(',');
  Serial.print(next, HEX);
  Serial.print(',');
  Serial.print(e2);
  Serial.print(',');
  Serial.println(e3);
  // SPI: the first answer is queued by the test, the rest loop back
  SPI.begin();
  SPI.beginTransaction(SPISettings(1000000, MSBFIRST, SPI_MODE0));
  digitalWrite(SS, LOW);
  uint8_t a = SPI.transfer(0x9F);
  uint8_t b = SPI.transfer(0x5A);
  uint16_t w = SPI.transfer16(0x1234);
  digitalWrite(SS, HIGH);
  SPI.endTransaction();
  Serial.print("spi=");
  Serial.print(a, HEX);
  Serial.print(',');
  Serial.print(b, HEX);
  Serial.print(',');
  Serial.println(w, HEX);
  // Servo at 90 degrees, a 100 ms tone of 440 Hz
  servo.attach(9);
  servo.write(90);
  tone(8, 440, 100);
  // SoftwareSerial: "hi" on pin 11, then echo what pin 10 receives
  soft.begin(9600);
  soft.print("hi");
  Serial.println("ready");
}

void loop() {
  while (soft.available()) Serial.write(soft.read());
}
