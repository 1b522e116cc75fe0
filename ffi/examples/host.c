/* host.c: the platform hooks of plan.c on a hosted system (stdout), and main. */
#include <stdio.h>

void example_write(const char *s);
void example_step_begin(void);
void example_step_end(void);
int drcc_example(void);

void example_write(const char *s) { fputs(s, stdout); }
void example_step_begin(void) {}
void example_step_end(void) {}

int main(void) { return drcc_example(); }
