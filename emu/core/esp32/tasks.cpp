// tasks.cpp - FreeRTOS tasks of the HUZZAH32 in virtual time. Each task is a
// fiber (ucontext) of the board; the sketch's setup()/loop() is loopTask
// (priority 1, core 1, arduino-esp32's), on the board's own fiber. The
// scheduler is cooperative and deterministic: the running task keeps the
// CPU until it blocks (delay, vTaskDelay, a queue/semaphore/notification
// wait: wait_until) or yields (yield, taskYIELD, the end of a loop() pass);
// then the ready task of the highest priority runs, equal priorities the
// one that ran least recently, ties by creation order. When no task is ready
// the clock advances (inputs and ISRs at their instants) to the first
// deadline or to an ISR that readies one. A task does not preempt a running
// one when its delay ends: it runs at the running task's next blocking or
// yielding call (two cores and time slicing are not modelled).
//
// The fast-forward (ff.cpp) compares the sketch's memory across loop()
// passes on one fiber; with tasks the other fibers' stacks and their
// interleaving are outside what it sees, so a board that creates a task is
// not fast-forwarded from then on (exact, just not skipped).
#include <sys/mman.h>
#include <ucontext.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "Arduino.h"
#include "freertos/task.h"
#include "rtod_core.h"

struct rtod_task {
  int id = 0;
  std::string name;
  TaskFunction_t fn = nullptr;
  void* param = nullptr;
  UBaseType_t prio = 1;
  BaseType_t core = 1;
  ucontext_t ctx;
  uint8_t* mem = nullptr;   // stack mapping (guard page first); null: loopTask (the board's fiber)
  size_t mem_size = 0;
  bool blocked = false, suspended = false, deleted = false;
  uint64_t deadline = 0;
  bool (*pred)(void*) = nullptr;
  void* pctx = nullptr;
  uint64_t last_run = 0;
  uint32_t notify = 0;
  bool notified = false;
};

namespace rtod {
// the task table is core state changed only after a mutate() (RTOD_CORE_STATE):
// outside the memory the fast-forward compares (1.1 KB of loopTask alone)
bool tasks_on RTOD_CORE_STATE = false;

namespace {
const size_t kTaskStack = 256 * 1024;   // native code needs more stack than Xtensa: one size for all
const size_t kTaskGuard = 64 * 1024;

rtod_task loop_task RTOD_CORE_STATE;
std::vector<rtod_task*> tasks RTOD_CORE_STATE;   // creation order; [0] is loopTask
rtod_task* cur RTOD_CORE_STATE = nullptr;
std::vector<rtod_task*> zombies RTOD_CORE_STATE;   // deleted themselves: freed once off their stack
uint64_t seq RTOD_CORE_STATE = 0;

void ensure_loop_task() {
  if (cur) return;
  mutate();   // the table is made (from a query too: its first call changes core state)
  loop_task.id = 0;
  loop_task.name = "loopTask";
  loop_task.prio = 1;
  loop_task.core = 1;   // ARDUINO_RUNNING_CORE
  tasks.push_back(&loop_task);
  cur = &loop_task;
}

void free_task(rtod_task* t) {
  if (t->mem) munmap(t->mem, t->mem_size);
  delete t;
}

void reap() {
  for (rtod_task* z : zombies)
    if (z != cur) free_task(z);
  zombies.erase(std::remove_if(zombies.begin(), zombies.end(), [](rtod_task* z) { return z != cur; }), zombies.end());
}

bool ready(rtod_task* t) {
  if (t->deleted || t->suspended) return false;
  return !t->blocked || g.now >= t->deadline || t->pred(t->pctx);
}

rtod_task* pick() {
  rtod_task* best = nullptr;
  for (rtod_task* t : tasks)
    if (ready(t) && (!best || t->prio > best->prio || (t->prio == best->prio && t->last_run < best->last_run))) best = t;
  return best;
}

bool any_ready() {
  for (rtod_task* t : tasks)
    if (ready(t)) return true;
  return false;
}

void switch_to(rtod_task* n) {
  rtod_task* prev = cur;
  cur = n;
  n->last_run = ++seq;
  g.st.yields++;
  swapcontext(&prev->ctx, &n->ctx);
  reap();
}

// run someone else until this task is ready again, advancing the clock when
// nobody is
void run_others() {
  rtod_task* me = cur;
  for (;;) {
    rtod_task* n = pick();
    if (n == me) return;
    if (n) {
      switch_to(n);
      if (ready(me)) return;   // resumed by a task that picked this one (else a ping-pong at one instant)
      continue;
    }
    uint64_t first = kNever;
    for (rtod_task* t : tasks)
      if (!t->deleted && !t->suspended && t->blocked && t->deadline < first) first = t->deadline;
    wait_alone(first, [] { return any_ready(); });
  }
}

[[noreturn]] void task_entry() {
  rtod_task* me = cur;
  reap();
  try {
    me->fn(me->param);
    throw FirmwareError("FreeRTOS task \"" + me->name + "\" returned from its function (call vTaskDelete(NULL); the chip aborts)");
  } catch (const std::exception& e) {
    g.crash_msg = e.what();
  } catch (...) {
    g.crash_msg = "unknown C++ exception in task \"" + me->name + "\"";
  }
  g.crashed = true;
  fiber_escape();
}

rtod_task* of(TaskHandle_t h) {
  ensure_loop_task();
  return h ? h : cur;
}

void no_isr(const char* what) {
  if (g.in_isr) throw FirmwareError(std::string(what) + " called inside an ISR");
}
}  // namespace

// a reboot: every task's stack but the one running goes (that one is
// abandoned with the run: the reboot never returns to it); the table itself
// is restored with the firmware's memory
void tasks_forget() {
  for (rtod_task* t : tasks)
    if (t != cur && t->mem) munmap(t->mem, t->mem_size);
  for (rtod_task* z : zombies)
    if (z != cur && z->mem) munmap(z->mem, z->mem_size);
}

bool task_wait(uint64_t deadline, bool (*pred)(void*), void* ctx) {
  rtod_task* me = cur;
  me->blocked = true;
  me->deadline = deadline;
  me->pred = pred;
  me->pctx = ctx;
  run_others();
  me->blocked = false;
  return pred(ctx);
}

void task_yield() {
  rtod_task* me = cur;
  me->last_run = ++seq;   // equal priorities that are ready go first
  run_others();
}
}  // namespace rtod

using namespace rtod;

BaseType_t xTaskCreatePinnedToCore(TaskFunction_t fn, const char* name, uint32_t, void* param, UBaseType_t priority,
                                   TaskHandle_t* created, BaseType_t core_id) {
  if (!fn) return pdFAIL;
  mutate();
  charge(C_attach_interrupt);
  ensure_loop_task();
  size_t total = kTaskStack + kTaskGuard;
  void* mem = mmap(nullptr, total, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
  if (mem == MAP_FAILED) return pdFAIL;   // errCOULD_NOT_ALLOCATE_REQUIRED_MEMORY
  mprotect(mem, kTaskGuard, PROT_NONE);
  rtod_task* t = new rtod_task();
  t->id = (int)tasks.size();
  t->name = name ? name : "";
  t->fn = fn;
  t->param = param;
  t->prio = priority >= configMAX_PRIORITIES ? configMAX_PRIORITIES - 1 : priority;
  t->core = core_id;
  t->mem = (uint8_t*)mem;
  t->mem_size = total;
  getcontext(&t->ctx);
  t->ctx.uc_stack.ss_sp = (char*)mem + kTaskGuard;
  t->ctx.uc_stack.ss_size = kTaskStack;
  t->ctx.uc_link = nullptr;
  makecontext(&t->ctx, (void (*)())task_entry, 0);
  tasks.push_back(t);
  if (!tasks_on) {
    tasks_on = true;
    g.ff.enabled = false;   // see the top of this file
    g.ff.win_valid = false;
  }
  if (created) *created = t;
  return pdPASS;
}

void vTaskDelete(TaskHandle_t h) {
  no_isr("vTaskDelete");
  mutate();
  rtod_task* t = of(h);
  if (t->deleted) return;
  t->deleted = true;
  tasks.erase(std::find(tasks.begin(), tasks.end(), t));
  if (t == cur) {
    if (t != &loop_task) zombies.push_back(t);   // freed by the next task to run, off this stack
    for (;;) {
      rtod_task* n = pick();
      if (n) switch_to(n);   // never comes back
      uint64_t first = kNever;
      for (rtod_task* x : tasks)
        if (!x->suspended && x->blocked && x->deadline < first) first = x->deadline;
      wait_alone(first, [] { return any_ready(); });
    }
  }
  if (t != &loop_task) free_task(t);
}

void vTaskSuspend(TaskHandle_t h) {
  no_isr("vTaskSuspend");
  mutate();
  rtod_task* t = of(h);
  t->suspended = true;
  if (t == cur) run_others();   // comes back once vTaskResume made it ready
}

void vTaskResume(TaskHandle_t h) {
  if (!h) return;
  mutate();
  h->suspended = false;
}
BaseType_t xTaskResumeFromISR(TaskHandle_t h) {
  vTaskResume(h);
  return pdFALSE;
}

TaskHandle_t xTaskGetCurrentTaskHandle(void) { return of(nullptr); }
TaskHandle_t xTaskGetHandle(const char* name) {
  ensure_loop_task();
  for (rtod_task* t : tasks)
    if (name && t->name == name) return t;
  return nullptr;
}
char* pcTaskGetName(TaskHandle_t h) { return (char*)of(h)->name.c_str(); }
UBaseType_t uxTaskPriorityGet(TaskHandle_t h) { return of(h)->prio; }
void vTaskPrioritySet(TaskHandle_t h, UBaseType_t p) {
  mutate();
  of(h)->prio = p >= configMAX_PRIORITIES ? configMAX_PRIORITIES - 1 : p;
}
eTaskState eTaskGetState(TaskHandle_t h) {
  rtod_task* t = of(h);
  if (t->deleted) return eDeleted;
  if (t == cur) return eRunning;
  if (t->suspended) return eSuspended;
  return t->blocked && !(g.now >= t->deadline || t->pred(t->pctx)) ? eBlocked : eReady;
}
// the stack never touched, in bytes (the stack grows down from the top of
// the mapping, which starts zeroed); loopTask: its stack is the board's fiber
UBaseType_t uxTaskGetStackHighWaterMark(TaskHandle_t h) {
  rtod_task* t = of(h);
  const uint8_t* p = t->mem ? t->mem + kTaskGuard : (const uint8_t*)fiber_guard_begin() + fiber_guard_size();
  const uint8_t* end = t->mem ? t->mem + t->mem_size : p + fiber_stack_size();
  const uint8_t* bottom = p;
  while (p < end && *p == 0) p++;
  return (UBaseType_t)(p - bottom);
}
UBaseType_t uxTaskGetNumberOfTasks(void) {
  ensure_loop_task();
  return (UBaseType_t)tasks.size();
}
BaseType_t xTaskGetAffinity(TaskHandle_t h) { return of(h)->core; }
BaseType_t xPortGetCoreID(void) {
  rtod_task* t = of(nullptr);
  return t->core == tskNO_AFFINITY ? 0 : t->core;
}

// ---- notifications
static BaseType_t notify(rtod_task* t, uint32_t v, eNotifyAction a, uint32_t* prev) {
  mutate();
  if (prev) *prev = t->notify;
  bool was = t->notified;
  switch (a) {
    case eNoAction: break;
    case eSetBits: t->notify |= v; break;
    case eIncrement: t->notify++; break;
    case eSetValueWithOverwrite: t->notify = v; break;
    case eSetValueWithoutOverwrite:
      if (was) return pdFAIL;
      t->notify = v;
      break;
  }
  t->notified = true;
  return pdPASS;
}
BaseType_t xTaskNotify(TaskHandle_t h, uint32_t v, eNotifyAction a) { return notify(of(h), v, a, nullptr); }
BaseType_t xTaskNotifyAndQuery(TaskHandle_t h, uint32_t v, eNotifyAction a, uint32_t* prev) { return notify(of(h), v, a, prev); }
BaseType_t xTaskNotifyFromISR(TaskHandle_t h, uint32_t v, eNotifyAction a, BaseType_t* woken) {
  if (woken) *woken = pdFALSE;
  return notify(of(h), v, a, nullptr);
}
BaseType_t xTaskNotifyGive(TaskHandle_t h) { return notify(of(h), 0, eIncrement, nullptr); }
void vTaskNotifyGiveFromISR(TaskHandle_t h, BaseType_t* woken) {
  if (woken) *woken = pdFALSE;
  notify(of(h), 0, eIncrement, nullptr);
}
static uint64_t deadline_of(TickType_t wait) {
  return wait == portMAX_DELAY ? kNever : g.now + (uint64_t)wait * 1000000ull;
}
BaseType_t xTaskNotifyWait(uint32_t clear_on_entry, uint32_t clear_on_exit, uint32_t* value, TickType_t wait) {
  no_isr("xTaskNotifyWait");
  rtod_task* me = of(nullptr);
  if (!me->notified && (me->notify & clear_on_entry)) {
    mutate();
    me->notify &= ~clear_on_entry;
  }
  charge(C_yield);
  bool got = wait_until(deadline_of(wait), [me] { return me->notified; });
  if (value) *value = me->notify;
  if (!got) return pdFALSE;
  mutate();
  me->notify &= ~clear_on_exit;
  me->notified = false;
  return pdTRUE;
}
uint32_t ulTaskNotifyTake(BaseType_t clear_on_exit, TickType_t wait) {
  no_isr("ulTaskNotifyTake");
  rtod_task* me = of(nullptr);
  charge(C_yield);
  wait_until(deadline_of(wait), [me] { return me->notify != 0; });
  uint32_t v = me->notify;
  if (v) {
    mutate();
    me->notify = clear_on_exit ? 0 : v - 1;
  }
  if (me->notified) {
    mutate();
    me->notified = false;
  }
  return v;
}
BaseType_t xTaskNotifyStateClear(TaskHandle_t h) {
  rtod_task* t = of(h);
  BaseType_t was = t->notified ? pdTRUE : pdFALSE;
  if (was) {
    mutate();
    t->notified = false;
  }
  return was;
}
