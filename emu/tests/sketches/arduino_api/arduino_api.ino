// Conformance probe of the native core's Arduino API (emu/tests/test_core_arduino_api.py):
// String, Print, WCharacter, WMath in setup(), then Stream parsing of the
// text the test sends to Serial. One "name=value" line per check.
void show(const char* name, const String& v) {
  Serial.print(name);
  Serial.print('=');
  Serial.println(v);
}

void setup() {
  Serial.begin(115200);
  // --- String: constructors (number formatting goes through itoa/ltoa/dtostrf)
  show("s_hex", String(255, HEX));
  show("s_int_neg_hex", String(-1, HEX));
  show("s_long_neg_hex", String(-1L, HEX));
  show("s_bin", String(5, BIN));
  show("s_float", String(3.14159, 3));
  show("s_float_default", String(1.5f));
  show("s_char", String('a'));
  show("s_neg", String(-42));
  show("s_ulong", String(4000000000UL));
  // --- String: operations
  String s = "Hello";
  s += ", ";
  s += "world";
  s += '!';
  s += 7;
  show("s_concat", s);
  show("s_plus", String("a") + 1 + 'b' + 2.5);
  show("s_len", String(s.length()));
  show("s_index", String(s.indexOf('o')) + "," + String(s.lastIndexOf('o')) + "," + String(s.indexOf("xyz")));
  show("s_sub", s.substring(7, 12));
  String r = s;
  r.replace("l", "L");
  show("s_replace", r);
  r.remove(2, 3);
  show("s_remove", r);
  r.toUpperCase();
  show("s_upper", r);
  String t = "  \tpad me \r\n";
  t.trim();
  show("s_trim", t);
  show("s_cmp", String(String("abc").compareTo("abd") < 0) + String(String("abc") == "abc") +
                    String(String("ABC").equalsIgnoreCase("abc")) + String(s.startsWith("Hell")) +
                    String(s.endsWith("!7")));
  show("s_toint", String(String("123abc").toInt()));
  show("s_tofloat", String(String("2.5").toFloat(), 2));
  String c = "cat";
  c.setCharAt(0, 'b');
  show("s_charat", String(c.charAt(2)) + c + c[1]);
  show("s_flash", String(F("from flash")));
  // --- Print on Serial
  Serial.print("p_num=");
  Serial.print(-1, HEX);
  Serial.print(' ');
  Serial.print(1.23456, 4);
  Serial.print(' ');
  Serial.print(1e10);
  Serial.print(' ');
  Serial.print(NAN);
  Serial.print(' ');
  Serial.print(-0.5);
  Serial.print(' ');
  Serial.print(255, OCT);
  Serial.print(' ');
  Serial.println(F("flash"));
  // --- WCharacter, WMath
  show("w_class", String(isDigit('5')) + isAlpha('x') + isSpace('\t') + isPunct('!') + isHexadecimalDigit('f') +
                      isUpperCase('a') + isAlphaNumeric('_') + isWhitespace('\n') + isControl(7));
  show("w_toascii", String(toAscii(0xC1)) + "," + String(toUpperCase('q')));
  show("m_map", String(map(5, 0, 10, 0, 100)) + "," + String(makeWord(1, 2)) + "," + String(word(3, 4)) + "," +
                    String(constrain(20, 0, 10)));
  randomSeed(42);
  long a = random(100);
  long b = random(10, 20);
  show("m_random", String(a >= 0 && a < 100) + String(b >= 10 && b < 20));
  // --- Stream parsing of what the test sends
  Serial.setTimeout(200);
  long i1 = Serial.parseInt();
  long i2 = Serial.parseInt();
  float f = Serial.parseFloat();
  String until = Serial.readStringUntil(';');
  bool found = Serial.find((char*)"end");
  int nl = Serial.read();
  show("t_parse", String(i1) + "," + String(i2) + "," + String(f, 2) + ",[" + until + "]," + String(found) + "," +
                      String(nl));
  long none = Serial.parseInt(SKIP_NONE);
  int k = Serial.read();
  long ign = Serial.parseInt(SKIP_ALL, ',');
  int semi = Serial.read();
  char buf[8] = {0};
  size_t n = Serial.readBytes(buf, 3);
  char line[8] = {0};
  size_t m = Serial.readBytesUntil('\n', line, sizeof(line) - 1);
  show("t_more", String(none) + "," + String((char)k) + "," + String(ign) + "," + String((char)semi) + "," +
                     String(n) + buf + "," + String(m) + line);
  unsigned long t0 = millis();
  long z = Serial.parseInt();
  unsigned long dt = millis() - t0;
  show("t_timeout", String(z) + "," + String(dt));
}

void loop() {}
