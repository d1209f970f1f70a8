"""The ``google`` engine against the real google-cloud-speech client library, offline.

There is no network here, so Google's service is replaced by a gRPC server on localhost
that implements ``google.cloud.speech.v1.Speech/StreamingRecognize``: it records the
requests the real ``SpeechClient`` serialised and answers with canned results. Everything
on the client side (request types, the streaming helper, protobuf wire format, response
parsing, gRPC errors) is the library's own code.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator
from concurrent import futures
from pathlib import Path
from typing import Any

import grpc
import numpy as np
import pytest
from google.cloud import speech

from language.stt import MAX_PHRASE_HINTS, SAMPLE_RATE_HZ, GoogleSpeechToText, create_stt
from language.vocabulary import OBJECT_WORDS
from semnav.errors import ConfigError, DriverError

SECRET = "-----BEGIN PRIVATE KEY-----\nTOP-SECRET-KEY-MATERIAL-1234\n-----END PRIVATE KEY-----\n"


class FakeSpeechService:
    """StreamingRecognize as Google's server would see it: config first, then audio."""

    def __init__(self, replies: list[Any], abort: grpc.StatusCode | None = None) -> None:
        self.replies = replies
        self.abort = abort
        self.requests: list[Any] = []
        self.metadata: list[tuple[str, str]] = []

    def streaming_recognize(self, request_iterator: Iterator[Any], context: Any) -> Iterator[Any]:
        self.metadata = list(context.invocation_metadata())
        for request in request_iterator:
            self.requests.append(request)
        if self.abort is not None:
            context.abort(self.abort, "the request had invalid authentication credentials")
        yield from self.replies


@pytest.fixture
def google_server():
    """Start a local Speech service; yields (make_engine(replies, abort=None, **options), service list)."""
    servers, services = [], []

    def start(replies: list[Any], abort: grpc.StatusCode | None = None, **options: Any) -> GoogleSpeechToText:
        from google.auth.credentials import AnonymousCredentials
        from google.cloud.speech_v1.services.speech.transports import SpeechGrpcTransport

        service = FakeSpeechService(replies, abort)
        handler = grpc.method_handlers_generic_handler("google.cloud.speech.v1.Speech", {
            "StreamingRecognize": grpc.stream_stream_rpc_method_handler(
                service.streaming_recognize,
                request_deserializer=speech.StreamingRecognizeRequest.deserialize,
                response_serializer=speech.StreamingRecognizeResponse.serialize,
            ),
        })
        server = grpc.server(futures.ThreadPoolExecutor(max_workers=2))
        server.add_generic_rpc_handlers((handler,))
        port = server.add_insecure_port("127.0.0.1:0")
        server.start()
        servers.append(server)
        services.append(service)
        transport = SpeechGrpcTransport(channel=grpc.insecure_channel(f"127.0.0.1:{port}"),
                                        credentials=AnonymousCredentials())
        client = speech.SpeechClient(transport=transport)
        return GoogleSpeechToText(client=client, **options)

    yield start, services
    for server in servers:
        server.stop(grace=None)


def _final(*alternatives: tuple[str, float]) -> Any:
    return speech.StreamingRecognizeResponse(results=[speech.StreamingRecognitionResult(
        is_final=True,
        alternatives=[speech.SpeechRecognitionAlternative(transcript=t, confidence=c) for t, c in alternatives],
    )])


def _tone(seconds: float) -> np.ndarray:
    t = np.arange(round(seconds * SAMPLE_RATE_HZ)) / SAMPLE_RATE_HZ
    return (0.5 * np.sin(2 * np.pi * 220 * t)).astype(np.float32)


def test_streaming_sends_config_then_audio_and_reads_final_results(google_server) -> None:
    start, services = google_server
    interim = speech.StreamingRecognizeResponse(results=[speech.StreamingRecognitionResult(
        is_final=False, alternatives=[speech.SpeechRecognitionAlternative(transcript="take me")])])
    engine = start([interim, _final(("take me to the fridge", 0.91), ("take me to the bridge", 0.4))],
                   alternatives=2, chunk_ms=100)
    audio = _tone(0.95)
    heard = engine.transcribe(audio, SAMPLE_RATE_HZ)

    assert heard.text == "take me to the fridge"
    assert heard.confidence == pytest.approx(0.91, abs=1e-6)
    assert heard.engine == "google" and heard.language == "en-US"
    assert [t for t, _ in heard.alternatives] == ["take me to the fridge", "take me to the bridge"]
    assert [c for _, c in heard.alternatives] == pytest.approx([0.91, 0.4])  # float32 on the wire
    assert heard.audio_s == pytest.approx(0.95)

    requests = services[0].requests
    first = requests[0]
    assert first.audio_content == b""  # the first request carries only the configuration
    config = first.streaming_config.config
    assert config.encoding == speech.RecognitionConfig.AudioEncoding.LINEAR16
    assert config.sample_rate_hertz == 16000 and config.language_code == "en-US"
    assert config.max_alternatives == 2 and config.audio_channel_count == 1
    assert first.streaming_config.single_utterance is True
    hints = list(config.speech_contexts[0].phrases)
    assert "fridge" in hints and "cell phone" in hints and "telly" in hints
    assert set(hints) == {p for phrases in OBJECT_WORDS.values() for p in phrases}

    chunks = [r.audio_content for r in requests[1:]]
    assert all("streaming_config" not in r for r in requests[1:])
    assert [len(c) for c in chunks] == [3200] * 9 + [1600]  # 100 ms of 16-bit samples each, then the rest
    pcm = np.frombuffer(b"".join(chunks), dtype="<i2")
    assert np.allclose(pcm / 32767.0, audio, atol=1.0 / 32767)  # the samples themselves, little-endian


def test_audio_is_resampled_to_16_khz_before_it_is_sent(google_server) -> None:
    start, services = google_server
    engine = start([_final(("go to the couch", 0.8))])
    heard = engine.transcribe(np.zeros(44100, np.float32), 44100)
    assert heard.text == "go to the couch"
    sent = sum(len(r.audio_content) for r in services[0].requests[1:])
    assert sent == 2 * 16000


def test_several_final_results_are_joined(google_server) -> None:
    start, _ = google_server
    engine = start([_final(("hi robot", 0.9)), _final(("find my phone", 0.7))])
    heard = engine.transcribe(_tone(0.3), SAMPLE_RATE_HZ)
    assert heard.text == "hi robot find my phone"
    assert heard.confidence == pytest.approx(0.8)
    assert [t for t, _ in heard.alternatives] == ["hi robot find my phone"]


def test_nothing_recognised_is_an_empty_transcript(google_server) -> None:
    start, _ = google_server
    heard = start([]).transcribe(_tone(0.2), SAMPLE_RATE_HZ)
    assert heard.text == "" and heard.confidence == 0.0 and heard.segments == ()


def test_custom_phrase_hints_are_sent_and_capped(google_server) -> None:
    start, services = google_server
    many = [f"object {i}" for i in range(MAX_PHRASE_HINTS + 50)]
    start([_final(("x", 0.5))], phrase_hints=many).transcribe(_tone(0.1), SAMPLE_RATE_HZ)
    sent = list(services[0].requests[0].streaming_config.config.speech_contexts[0].phrases)
    assert sent == many[:MAX_PHRASE_HINTS]
    with pytest.raises(ConfigError, match="at most 100 characters"):
        start([], phrase_hints=["x" * 101])


def test_server_errors_become_driver_errors_without_the_request(google_server, caplog) -> None:
    start, _ = google_server
    engine = start([], abort=grpc.StatusCode.UNAUTHENTICATED)
    caplog.set_level(logging.DEBUG)
    with pytest.raises(DriverError, match="Google speech-to-text failed: Unauthenticated.*invalid authentication"):
        engine.transcribe(_tone(0.2), SAMPLE_RATE_HZ)


def test_error_in_a_response_is_reported(google_server) -> None:
    from google.rpc import status_pb2

    start, _ = google_server
    broken = speech.StreamingRecognizeResponse(error=status_pb2.Status(code=3, message="bad audio encoding"))
    with pytest.raises(DriverError, match="bad audio encoding \\(code 3\\)"):
        start([broken]).transcribe(_tone(0.2), SAMPLE_RATE_HZ)


def test_missing_key_file(tmp_path: Path) -> None:
    with pytest.raises(DriverError, match="credentials file .*missing.json does not exist"):
        create_stt("google", credentials_file=tmp_path / "missing.json")


def test_bad_key_file_error_never_quotes_the_key(tmp_path: Path, caplog) -> None:
    key = tmp_path / "key.json"
    key.write_text(json.dumps({
        "type": "service_account", "project_id": "demo", "private_key_id": "abc123",
        "private_key": SECRET, "client_email": "robot@demo.iam.gserviceaccount.com",
        "client_id": "1", "token_uri": "https://oauth2.googleapis.com/token",
    }))
    caplog.set_level(logging.DEBUG)
    with pytest.raises(DriverError, match="is not a usable service-account key") as info:
        GoogleSpeechToText(credentials_file=key)
    assert "TOP-SECRET" not in str(info.value)
    assert info.value.__cause__ is None and info.value.__suppress_context__  # no chained traceback with the key
    assert "TOP-SECRET" not in caplog.text


def test_no_default_credentials(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("GOOGLE_APPLICATION_CREDENTIALS", raising=False)
    monkeypatch.setenv("CLOUDSDK_CONFIG", str(tmp_path))  # no gcloud application-default login here
    monkeypatch.setenv("NO_GCE_CHECK", "True")  # do not wait for a metadata server
    with pytest.raises(DriverError, match="no Google Cloud credentials were found.*GOOGLE_APPLICATION_CREDENTIALS"):
        create_stt("google")


def test_bad_options() -> None:
    with pytest.raises(ConfigError, match="chunk_ms must be between"):
        GoogleSpeechToText(chunk_ms=5, client=object())
    with pytest.raises(ConfigError, match="either client or credentials_file"):
        GoogleSpeechToText(client=object(), credentials_file="key.json")
