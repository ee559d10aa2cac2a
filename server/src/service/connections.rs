//! Connections per client address. A client that opens connections until the server runs out of
//! file descriptors would lock every other client out, so one peer address may hold at most
//! `Limits::max_connections_per_ip` open at once. A connection beyond it is closed as soon as it
//! is accepted, before any HTTP/2 is spoken (its client sees UNAVAILABLE), and a warning names
//! the address; the seat is free again the moment one of its connections closes.

use std::collections::HashMap;
use std::net::IpAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;
use tokio_stream::{Stream, StreamExt};
use tonic::transport::server::{Connected, TcpConnectInfo};

/// Open connections by peer address.
#[derive(Clone, Debug, Default)]
pub struct ConnectionCounts(Arc<Mutex<HashMap<IpAddr, usize>>>);

impl ConnectionCounts {
    /// A seat for one more connection from `ip`, unless it already holds `max`.
    fn admit(&self, ip: IpAddr, max: usize) -> Option<Seat> {
        let mut counts = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let open = counts.entry(ip).or_default();
        if *open >= max {
            return None;
        }
        *open += 1;
        Some(Seat {
            counts: self.clone(),
            ip,
        })
    }

    /// Connections open from `ip`.
    pub fn open_from(&self, ip: IpAddr) -> usize {
        let counts = self.0.lock().unwrap_or_else(|e| e.into_inner());
        counts.get(&ip).copied().unwrap_or(0)
    }
}

/// One open connection's place in the count, given back when the connection is dropped.
#[derive(Debug)]
struct Seat {
    counts: ConnectionCounts,
    ip: IpAddr,
}

impl Drop for Seat {
    fn drop(&mut self) {
        let mut counts = self.counts.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(open) = counts.get_mut(&self.ip) {
            *open -= 1;
            if *open == 0 {
                counts.remove(&self.ip);
            }
        }
    }
}

/// An accepted connection holding its seat.
#[derive(Debug)]
pub struct CountedStream {
    inner: TcpStream,
    _seat: Seat,
}

/// The accepted connections of `incoming` that fit under `max` per peer address; the others
/// are closed on the spot.
pub fn bounded(
    incoming: impl Stream<Item = std::io::Result<TcpStream>>,
    max: usize,
    counts: ConnectionCounts,
) -> impl Stream<Item = std::io::Result<CountedStream>> {
    incoming.filter_map(move |accepted| {
        let stream = match accepted {
            Ok(stream) => stream,
            Err(e) => return Some(Err(e)),
        };
        // A socket whose peer is already gone has nothing to serve.
        let peer = stream.peer_addr().ok()?;
        match counts.admit(peer.ip(), max) {
            Some(seat) => Some(Ok(CountedStream {
                inner: stream,
                _seat: seat,
            })),
            None => {
                tracing::warn!(%peer, max, "refused a connection: its address already holds the most connections allowed (--max-connections-per-ip)");
                None
            }
        }
    })
}

impl Connected for CountedStream {
    type ConnectInfo = TcpConnectInfo;

    fn connect_info(&self) -> TcpConnectInfo {
        self.inner.connect_info()
    }
}

impl AsyncRead for CountedStream {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_read(cx, buf)
    }
}

impl AsyncWrite for CountedStream {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[std::io::IoSlice<'_>],
    ) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_address_holds_at_most_its_seats_and_gets_them_back() {
        let counts = ConnectionCounts::default();
        let (a, b): (IpAddr, IpAddr) = ("10.0.0.1".parse().unwrap(), "10.0.0.2".parse().unwrap());
        let first = counts.admit(a, 2).unwrap();
        let second = counts.admit(a, 2).unwrap();
        assert!(counts.admit(a, 2).is_none(), "a third seat for a");
        let other = counts.admit(b, 2).expect("b counts apart");
        assert_eq!((counts.open_from(a), counts.open_from(b)), (2, 1));
        drop(first);
        assert_eq!(counts.open_from(a), 1);
        let again = counts
            .admit(a, 2)
            .expect("a closed connection frees its seat");
        drop((second, again, other));
        assert!(
            counts.0.lock().unwrap().is_empty(),
            "no address left behind"
        );
    }
}
