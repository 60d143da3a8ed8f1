// calls a function defined further down (needs the IDE's prototypes)
String greeting;
void setup() {
  Serial.begin(9600);
  greeting = makeGreeting("rig", 3);
  Serial.println(greeting);
  Serial.println(String(255, HEX) + " " + String(-1, HEX) + " " + String(3.14159, 3));
  Serial.print(F("flash ")); Serial.println(isDigit('7') ? "digit" : "no");
}
void loop() {}
void serialEvent() {
  int v = Serial.parseInt();
  Serial.print("got ");
  Serial.println(v * 2);
}
String makeGreeting(const char* who, int n) {
  String s = "hello ";
  s += who;
  s += '#';
  s += n;
  return s;
}
