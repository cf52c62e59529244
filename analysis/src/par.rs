//! Independent work on every core, with results in input order: what makes a sweep's output
//! identical whatever the number of threads (each item is a pure function of itself — a fault's
//! episodes are seeded by the fault's own seeds — so only the order of the results could
//! differ, and it does not).
use crate::Result;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The number of threads of a `--threads` flag: the given count, or every core.
pub fn threads(given: Option<usize>) -> usize {
    given.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1)
}

/// A `--threads N` value: a count of at least 1 (the CLI's parser refuses 0, exit 2, before any
/// work).
pub fn parse_threads(text: &str) -> std::result::Result<usize, String> {
    match text.parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// `f` of every item, on `threads` threads (items handed out one at a time, so that uneven
/// items balance), the results in the items' order; the first error by item order is returned.
pub fn map<I: Sync, T: Send>(items: &[I], threads: usize, f: impl Fn(&I) -> Result<T> + Sync) -> Result<Vec<T>> {
    let threads = threads.clamp(1, items.len().max(1));
    if threads == 1 {
        return items.iter().map(&f).collect();
    }
    let next = AtomicUsize::new(0);
    let done: Mutex<Vec<(usize, Result<T>)>> = Mutex::new(Vec::with_capacity(items.len()));
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = f(item);
                    let failed = r.is_err();
                    done.lock().unwrap_or_else(|e| e.into_inner()).push((i, r));
                    if failed {
                        // The others finish the item they hold and stop.
                        next.store(items.len(), Ordering::Relaxed);
                        break;
                    }
                }
            });
        }
    });
    let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_keep_the_items_order_on_any_number_of_threads() {
        let items: Vec<u64> = (0..100).collect();
        let one = map(&items, 1, |&x| Ok(x * x)).expect("one");
        for t in [2, 3, 8, 200] {
            assert_eq!(map(&items, t, |&x| Ok(x * x)).expect("many"), one);
        }
        let err = map(&items, 4, |&x| if x == 37 { Err(crate::Error::BadInput(format!("item {x}"))) } else { Ok(x) });
        assert!(err.is_err());
        assert!(map::<u64, u64>(&[], 4, |&x| Ok(x)).expect("empty").is_empty());
    }
}
