/*
 * thread_stop.h - stopping a helper thread that sleeps on a condition variable until a flag is
 * set (the store's insert thread, the pool's waiter thread, the callback sender): the flag set
 * under the thread's mutex, every waiter woken, the thread joined. Header-only and a leaf (it
 * includes nothing of the project), so the store and the server share it without a circle.
 */
#ifndef THREAD_STOP_H
#define THREAD_STOP_H

#include <pthread.h>

static inline void thread_stop(pthread_mutex_t *lock, pthread_cond_t *cond, int *flag,
                               pthread_t thread)
{
  pthread_mutex_lock(lock);
  *flag = 1;
  pthread_cond_broadcast(cond);
  pthread_mutex_unlock(lock);
  pthread_join(thread, NULL);
}

#endif
