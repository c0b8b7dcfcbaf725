/* How much CPU an idle OpenMP thread burns after a parallel region, under a given wait policy
   (docs/benchmarks.md, "Two threads: the OpenMP wait policy"). Not built by CMake:
     gcc -O2 -fopenmp bench/omp_idle_spin.c -o /tmp/omp_idle_spin
     for v in 1000000 10000000 100000000; do GOMP_SPINCOUNT=$v /tmp/omp_idle_spin; done
     OMP_WAIT_POLICY=PASSIVE /tmp/omp_idle_spin */
#include <omp.h>
#include <stdio.h>
#include <unistd.h>
#include <time.h>
int main(){
  double s=0;
  #pragma omp parallel for reduction(+:s) num_threads(2)
  for(int i=0;i<1000000;i++) s+=i*0.5;
  struct timespec a,b; clock_gettime(CLOCK_PROCESS_CPUTIME_ID,&a);
  sleep(4);
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID,&b);
  printf("%g cpu s burnt while idle for 4 s (s=%g)\n",(b.tv_sec-a.tv_sec)+(b.tv_nsec-a.tv_nsec)*1e-9,s);
}
