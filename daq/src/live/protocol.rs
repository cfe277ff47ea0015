//! The Foxglove WebSocket protocol, server side: the handshake's choices, the JSON
//! messages the server sends, the client's requests, and the binary message frame.
//! Pure functions on values, so the tests check them without a socket.
//!
//! The protocol is the one `@foxglove/ws-protocol` speaks (its `FoxgloveClient`, the
//! Lichtblick app) and the Foxglove SDK speaks under the name `foxglove.sdk.v1`; the
//! messages used here are the same under both names:
//! - server → client, text: `serverInfo`, `advertise`, `unadvertise`, `status`;
//! - server → client, binary: opcode 1 (message data), then the subscription id (u32),
//!   the log time in ns (u64) and the message bytes, little-endian;
//! - client → server, text: `subscribe`, `unsubscribe` (anything else is answered with
//!   a warning status and otherwise ignored).

use serde::Deserialize;
use serde_json::json;

/// The subprotocol names Bellows accepts, in the order it prefers them when a client
/// offers several.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.websocket.v1", "foxglove.sdk.v1"];

/// Binary opcode of a message-data frame.
pub const MESSAGE_DATA: u8 = 1;

/// Status levels of a `status` message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Information.
    Info = 0,
    /// A warning (a limit crossed, a client falling behind).
    Warning = 1,
    /// An error (the writer stopped).
    Error = 2,
}

/// The subprotocol to answer with, from the values of the client's
/// `Sec-WebSocket-Protocol` headers (each a comma-separated list); `None` when it
/// offers none that Bellows speaks.
pub fn choose_subprotocol<'a>(offered: impl IntoIterator<Item = &'a str>) -> Option<&'static str> {
    let offered: Vec<&str> = offered.into_iter().flat_map(|h| h.split(',')).map(str::trim).collect();
    SUBPROTOCOLS.into_iter().find(|p| offered.contains(p))
}

/// The `token` parameter of a request's query string (`/?token=abc`), percent-decoded.
pub fn query_token(query: Option<&str>) -> Option<String> {
    query?.split('&').find_map(|kv| kv.strip_prefix("token=")).map(percent_decode)
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        match b[i] {
            b'%' if i + 2 < b.len() => match (hex(b[i + 1]), hex(b[i + 2])) {
                (Some(h), Some(l)) => {
                    out.push((h * 16 + l) as u8);
                    i += 3;
                    continue;
                }
                _ => out.push(b'%'),
            },
            b'+' => out.push(b' '),
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Compare two tokens in time that does not depend on where they differ.
pub fn same_token(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// One channel as the viewer sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelAd {
    /// The live id (stable for the whole run, across file rotation).
    pub id: u32,
    /// The MCAP topic.
    pub topic: String,
    /// The message encoding (`protobuf`).
    pub encoding: String,
    /// The schema's name (`bellows.CanFrame`).
    pub schema_name: String,
    /// The schema's encoding (`protobuf`).
    pub schema_encoding: String,
    /// The schema: a `FileDescriptorSet`, sent base64-encoded as the protocol asks for
    /// binary schemas.
    pub schema: Vec<u8>,
}

/// `serverInfo`: the first message on every connection.
pub fn server_info(name: &str, session_id: &str, metadata: &[(&str, String)]) -> String {
    let metadata: serde_json::Map<String, serde_json::Value> =
        metadata.iter().map(|(k, v)| (k.to_string(), json!(v))).collect();
    json!({
        "op": "serverInfo",
        "name": name,
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": metadata,
        "sessionId": session_id,
    })
    .to_string()
}

/// `advertise` for `channels`.
pub fn advertise<'a>(channels: impl IntoIterator<Item = &'a ChannelAd>) -> String {
    use base64::Engine;
    let list: Vec<serde_json::Value> = channels
        .into_iter()
        .map(|c| {
            json!({
                "id": c.id,
                "topic": c.topic,
                "encoding": c.encoding,
                "schemaName": c.schema_name,
                "schema": base64::engine::general_purpose::STANDARD.encode(&c.schema),
                "schemaEncoding": c.schema_encoding,
            })
        })
        .collect();
    json!({ "op": "advertise", "channels": list }).to_string()
}

/// A `status` message (shown in the viewer's problems list).
pub fn status(level: Level, message: &str, id: Option<&str>) -> String {
    let mut v = json!({ "op": "status", "level": level as u8, "message": message });
    if let Some(id) = id {
        v["id"] = json!(id);
    }
    v.to_string()
}

/// A message-data frame: opcode, subscription id, log time, the message.
pub fn message_data(out: &mut Vec<u8>, subscription: u32, log_time: u64, data: &[u8]) {
    out.clear();
    out.reserve(13 + data.len());
    out.push(MESSAGE_DATA);
    out.extend_from_slice(&subscription.to_le_bytes());
    out.extend_from_slice(&log_time.to_le_bytes());
    out.extend_from_slice(data);
}

/// One subscription of a `subscribe` request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Subscription {
    /// The client's id for it (it comes back in every message-data frame).
    pub id: u32,
    /// The channel it wants.
    pub channel_id: u32,
}

/// What a client asks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClientRequest {
    /// Start sending these channels.
    Subscribe(Vec<Subscription>),
    /// Stop sending these subscriptions.
    Unsubscribe(Vec<u32>),
    /// A request this server does not serve (`op`), or text that is no request.
    Unsupported(String),
}

#[derive(Deserialize)]
#[serde(tag = "op", rename_all = "camelCase")]
enum Wire {
    Subscribe {
        subscriptions: Vec<Subscription>,
    },
    #[serde(rename_all = "camelCase")]
    Unsubscribe {
        subscription_ids: Vec<u32>,
    },
}

/// Parse a client's text message.
pub fn parse_request(text: &str) -> ClientRequest {
    match serde_json::from_str::<Wire>(text) {
        Ok(Wire::Subscribe { subscriptions }) => ClientRequest::Subscribe(subscriptions),
        Ok(Wire::Unsubscribe { subscription_ids }) => ClientRequest::Unsubscribe(subscription_ids),
        Err(e) => {
            let op = serde_json::from_str::<serde_json::Value>(text)
                .ok()
                .and_then(|v| v.get("op").and_then(|o| o.as_str()).map(str::to_string));
            ClientRequest::Unsupported(match op {
                Some(op) if op != "subscribe" && op != "unsubscribe" => format!("`{op}` is not supported"),
                _ => format!("cannot read the request: {e}"),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn either_subprotocol_is_accepted_and_others_are_not() {
        assert_eq!(choose_subprotocol(["foxglove.websocket.v1"]), Some("foxglove.websocket.v1"));
        assert_eq!(choose_subprotocol(["foxglove.sdk.v1"]), Some("foxglove.sdk.v1"));
        // A list in one header, or several headers; spaces around the commas.
        assert_eq!(choose_subprotocol(["x, foxglove.sdk.v1 ,y"]), Some("foxglove.sdk.v1"));
        assert_eq!(choose_subprotocol(["foxglove.sdk.v1", "foxglove.websocket.v1"]), Some("foxglove.websocket.v1"));
        // foxglove.sdk.v1.1 references a schema table this server does not send.
        assert_eq!(choose_subprotocol(["foxglove.sdk.v1.1"]), None);
        assert_eq!(choose_subprotocol(Vec::<&str>::new()), None);
    }

    #[test]
    fn tokens_are_read_from_the_query_and_compared_whole() {
        assert_eq!(query_token(Some("token=abc")).as_deref(), Some("abc"));
        assert_eq!(query_token(Some("a=1&token=a%2Fb%20c")).as_deref(), Some("a/b c"));
        assert_eq!(query_token(Some("a=1")), None);
        assert_eq!(query_token(None), None);
        assert_eq!(query_token(Some("token=%4")).as_deref(), Some("%4"));
        assert!(same_token("s3cret", "s3cret"));
        assert!(!same_token("s3cret", "s3creT"));
        assert!(!same_token("s3cret", "s3cre"));
    }

    #[test]
    fn message_data_is_opcode_subscription_time_payload() {
        let mut b = Vec::new();
        message_data(&mut b, 7, 0x0102_0304_0506_0708, b"xy");
        assert_eq!(b, [1, 7, 0, 0, 0, 8, 7, 6, 5, 4, 3, 2, 1, b'x', b'y']);
    }

    #[test]
    fn advertise_and_requests_follow_the_spec() {
        let c = ChannelAd {
            id: 3,
            topic: "/frames/can0".into(),
            encoding: "protobuf".into(),
            schema_name: "bellows.CanFrame".into(),
            schema_encoding: "protobuf".into(),
            schema: vec![0, 255],
        };
        let v: serde_json::Value = serde_json::from_str(&advertise([&c])).unwrap();
        assert_eq!(v["op"], "advertise");
        assert_eq!(v["channels"][0]["id"], 3);
        assert_eq!(v["channels"][0]["schemaName"], "bellows.CanFrame");
        assert_eq!(v["channels"][0]["schema"], "AP8=");
        let s: serde_json::Value = serde_json::from_str(&status(Level::Warning, "m", Some("x"))).unwrap();
        assert_eq!((s["level"].as_u64(), s["id"].as_str()), (Some(1), Some("x")));
        assert_eq!(
            parse_request(r#"{"op":"subscribe","subscriptions":[{"id":0,"channelId":3}]}"#),
            ClientRequest::Subscribe(vec![Subscription { id: 0, channel_id: 3 }])
        );
        assert_eq!(
            parse_request(r#"{"op":"unsubscribe","subscriptionIds":[0,2]}"#),
            ClientRequest::Unsubscribe(vec![0, 2])
        );
        assert!(
            matches!(parse_request(r#"{"op":"getParameters"}"#), ClientRequest::Unsupported(m) if m.contains("getParameters"))
        );
        assert!(matches!(parse_request("not json"), ClientRequest::Unsupported(_)));
        assert!(
            matches!(parse_request(r#"{"op":"subscribe"}"#), ClientRequest::Unsupported(m) if m.contains("cannot read"))
        );
    }
}
