"""Language benchmarks: intent latency, STT real-time factor, response time after speech.

Run: ``nice .venv/bin/python bench/bench_language.py [--commands 200] [--spoken 24] [--realtime 12]``

Figures printed:
* intent classifier latency per command (median, p95), one command at a time, against the
  keyword baseline (its peer) in the same run; goal <= 15 ms median;
* Whisper tiny.en (int8) real-time factor on espeak-ng speech: the default speech window
  against faster-whisper's own 30 s window (the peer), without the vocabulary prompt and
  greedy (word error rate and label accuracy of each); goal <= 0.3;
* the n-best path (``--alternatives K``, default 5): whisper's K best transcripts, each
  classified, the most confident label kept (decode time, classification time, accuracy);
* response time from the end of speech to a label: the endpointer's silence wait
  (audio time) + recognition + classification (wall time), also for the n-best path;
  goal <= 0.5 s (the paper's robot took 5.54 s).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

import numpy as np  # noqa: E402


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commands", type=int, default=200, help="commands for the latency figure")
    parser.add_argument("--spoken", type=int, default=24, help="synthesized commands for STT figures")
    parser.add_argument("--realtime", type=int, default=12, help="utterances streamed in real time")
    parser.add_argument("--threads", type=int, default=2, help="whisper CPU threads")
    parser.add_argument("--intent-threads", type=int, default=1, help="torch threads for the classifier")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--alternatives", type=int, default=5,
                        help="also time the n-best path: whisper's K best transcripts, the most confident label")
    args = parser.parse_args()

    import torch

    from language.datagen import heldout_set
    from language.evaluate import SPEECH_VOICES, word_error_rate
    from language.intent import IntentClassifier
    from language.stt import Endpointer, StreamingRecognizer, WhisperSpeechToText
    from language.tts import TextToSpeech
    from language.vocabulary import KeywordMatcher

    torch.set_num_threads(args.intent_threads)
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, torch threads {torch.get_num_threads()}, load average "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}")

    rng = np.random.default_rng(args.seed)
    texts = [e.text for e in heldout_set(rng, per_class=3, negative_count=20)][: args.commands]
    clf = IntentClassifier.load(num_threads=args.intent_threads)
    for t in texts[:10]:
        clf.classify(t)
    # Wall time, and this thread's CPU time: with one torch thread the latter is the compute a
    # command costs, whatever else the shared machine runs (wall time adds waiting for a core).
    lat, cpu = [], []
    for t in texts:
        t0, c0 = time.perf_counter(), time.thread_time()
        clf.classify(t)
        lat.append(1000 * (time.perf_counter() - t0))
        cpu.append(1000 * (time.thread_time() - c0))
    matcher = KeywordMatcher()
    kw = []
    for t in texts:
        t0 = time.perf_counter()
        matcher.match(t)
        kw.append(1000 * (time.perf_counter() - t0))
    print(f"intent latency over {len(texts)} commands: median {statistics.median(lat):.1f} ms, "
          f"p95 {_pct(lat, 95):.1f} ms (goal <= 15 ms median), CPU time median {statistics.median(cpu):.1f} ms "
          f"p95 {_pct(cpu, 95):.1f} ms, torch threads {torch.get_num_threads()}; keyword baseline median "
          f"{statistics.median(kw):.3f} ms, p95 {_pct(kw, 95):.3f} ms")

    clean = heldout_set(np.random.default_rng(args.seed + 1), per_class=1, negative_count=10, speech_noise=0.0)
    pick = np.random.default_rng(args.seed + 2).choice(len(clean), size=min(args.spoken, len(clean)), replace=False)
    spoken = [clean[int(i)] for i in pick]
    tts = TextToSpeech(speak_aloud=False)
    vrng = np.random.default_rng(args.seed + 3)
    audio = []
    for e in spoken:
        voice = SPEECH_VOICES[int(vrng.integers(len(SPEECH_VOICES)))]
        audio.append(tts.synthesize(e.text, voice=voice, rate_wpm=int(vrng.integers(130, 191)),
                                    pitch=int(vrng.integers(35, 66))))

    # The peer of the default speech window is faster-whisper's own 30 s window, same audio.
    engines = (("speech window, vocabulary prompt", {}), ("30 s window (faster-whisper), vocabulary prompt",
               {"window": "full"}), ("speech window, no prompt", {"initial_prompt": ""}),
               ("speech window, greedy", {"beam_size": 1}))
    for label, options in engines:
        stt = WhisperSpeechToText(cpu_threads=args.threads, **options)
        stt.transcribe(*audio[0])
        c0 = time.process_time()
        heard = [stt.transcribe(a, sr) for a, sr in audio]
        cpu_s = time.process_time() - c0
        rtf = sum(h.decode_s for h in heard) / sum(h.audio_s for h in heard)
        decode = [h.decode_s for h in heard]
        wer = word_error_rate([e.text for e in spoken], [h.text for h in heard])
        acc = np.mean([clf.classify(h.text).label == e.label for h, e in zip(heard, spoken, strict=True)])
        print(f"whisper tiny.en int8, {label}: real-time factor {rtf:.3f} (goal <= 0.3), decode median "
              f"{statistics.median(decode):.2f} s p95 {_pct(decode, 95):.2f} s, CPU {cpu_s / len(heard):.2f} s per "
              f"command, for {np.mean([h.audio_s for h in heard]):.1f} s "
              f"utterances ({cpu_s / sum(h.audio_s for h in heard):.3f} CPU-seconds per audio second), "
              f"WER {100 * wer:.1f} %, label accuracy {100 * acc:.1f} % ({len(heard)} commands)")
        if not options:
            main_stt = stt
    nbest_stt = None
    if args.alternatives > 1:
        nbest_stt = WhisperSpeechToText(cpu_threads=args.threads, alternatives=args.alternatives)
        nbest_stt.transcribe(*audio[0])
        heard = [nbest_stt.transcribe(a, sr) for a, sr in audio]
        t0 = time.perf_counter()
        labels = [clf.classify_alternatives([t for t, _ in h.alternatives] or [h.text]).label for h in heard]
        per_command_ms = 1000 * (time.perf_counter() - t0) / len(heard)
        acc = np.mean([label == e.label for label, e in zip(labels, spoken, strict=True)])
        print(f"whisper tiny.en int8, speech window, {args.alternatives} best transcripts, most confident label: "
              f"decode median {statistics.median([h.decode_s for h in heard]):.2f} s, classifying the "
              f"{np.mean([len(h.alternatives) for h in heard]):.1f} transcripts {per_command_ms:.1f} ms per command, "
              f"label accuracy {100 * acc:.1f} % ({len(heard)} commands)")

    # Response time, with audio arriving in real time (20 ms chunks, paced by the wall clock):
    # plain = wait for the endpointer, then recognise; speculative = StreamingRecognizer.
    modes = [("endpointer then recognise", False, main_stt), ("speculative (StreamingRecognizer)", True, main_stt)]
    if nbest_stt is not None:
        modes.append((f"speculative, {args.alternatives} best transcripts", True, nbest_stt))
    for label, speculate, engine in modes:
        responses, ep_delays, decodes = [], [], []
        for a, sr in audio[: args.realtime]:
            stream = np.concatenate([np.zeros(sr // 4, np.float32), a, np.zeros(2 * sr, np.float32)])
            voiced = np.flatnonzero(np.abs(a) > 0.01)
            speech_end_s = (sr // 4 + voiced[-1]) / sr
            ep = Endpointer(sr)
            rec = StreamingRecognizer(engine, ep) if speculate else None
            chunk = sr // 50
            t0 = time.perf_counter()
            text = None
            texts: list[str] = []
            for start in range(0, stream.size, chunk):
                due = t0 + (start + chunk) / sr
                time.sleep(max(0.0, due - time.perf_counter()))
                piece = stream[start:start + chunk]
                if rec is not None:
                    heard = rec.feed(piece)
                    if heard is not None:
                        text = heard.text
                        texts = [t for t, _ in heard.alternatives]
                        decodes.append(heard.decode_s)
                        break
                elif ep.feed(piece):
                    ep_delays.append((start + chunk) / sr - speech_end_s)
                    heard = main_stt.transcribe(ep.utterance(), 16000)
                    text = heard.text
                    decodes.append(heard.decode_s)
                    break
            if text is None:
                continue
            if len(texts) > 1:
                clf.classify_alternatives(texts)
            else:
                clf.classify(text)
            responses.append(time.perf_counter() - (t0 + speech_end_s))
            if rec is not None:
                rec.close()
        extra = f", end-of-speech detection median {statistics.median(ep_delays):.2f} s" if ep_delays else ""
        extra += (f", recognition wall time median {statistics.median(decodes):.2f} s, endpointer silence "
                  f"{Endpointer(16000).min_silence_ms:.0f} ms, load average {os.getloadavg()[0]:.1f}")
        print(f"response time end of speech -> label, {label}, {len(responses)} utterances in real time: "
              f"median {statistics.median(responses):.2f} s, p95 {_pct(responses, 95):.2f} s "
              f"(goal <= 0.5 s; paper 5.54 s){extra}")


if __name__ == "__main__":
    main()
