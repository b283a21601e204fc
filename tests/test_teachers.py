import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
import yaml

import rss_gym
from rss_gym.language import FileTeacher, GrammarTeacher, OpenAITeacher, SimilarityFilter, parse_instruction
from rss_gym.language.teachers import TeacherError


@pytest.mark.parametrize("suite", ["spatial", "object", "goal", "long"])
def test_grammar_teacher_gives_k_distinct_paraphrases_that_keep_the_intent(suite):
    train, evalt = GrammarTeacher("train"), GrammarTeacher("eval")
    for task in rss_gym.tasks(suite):
        a = train.paraphrases(task.instruction, 16, seed=0)
        b = evalt.paraphrases(task.instruction, 16, seed=0)
        assert len(set(a)) == 16 and len(set(b)) == 16
        assert not set(a) & set(b), "train and eval partitions must never share a phrasing"
        assert all(parse_instruction(p) == task.intent for p in a + b)
        assert a == train.paraphrases(task.instruction, 16, seed=0)
        assert a != train.paraphrases(task.instruction, 16, seed=1)


def test_grammar_teacher_on_unparseable_text_and_rewrite_variants():
    out = GrammarTeacher("eval").paraphrases("wipe the table clean", 3, seed=0)
    assert len(out) == 3
    r1 = GrammarTeacher("train").paraphrases("put the bowl on the plate", 4, variant="r1", seed=0)
    assert all("put the bowl on the plate" in r.lower() for r in r1)
    with pytest.raises(ValueError, match="valid variants"):
        GrammarTeacher().paraphrases("x", 2, variant="r9")
    with pytest.raises(ValueError, match="valid partitions"):
        GrammarTeacher("test")


def test_file_teacher_reads_json_and_yaml(tmp_path):
    table = {"Put the bowl on the plate.": ["Set the bowl onto the plate.", "Move the bowl to the plate."]}
    (tmp_path / "t.json").write_text(json.dumps(table))
    (tmp_path / "t.yaml").write_text(
        yaml.safe_dump({"put the bowl on the plate": {"r1": ["Calmly, put the bowl on the plate."]}})
    )
    t = FileTeacher(tmp_path / "t.json")
    out = t.paraphrases("put the bowl on the plate", 4, seed=0)
    assert len(out) == 4 and set(out) == set(table["Put the bowl on the plate."])
    assert FileTeacher(tmp_path / "t.yaml").paraphrases("put the bowl on the plate", 1, variant="r1") == [
        "Calmly, put the bowl on the plate."
    ]
    with pytest.raises(KeyError, match="no rewrites of 'press the button'"):
        t.paraphrases("press the button", 2)
    with pytest.raises(KeyError, match="no 'r3' rewrites"):
        t.paraphrases("put the bowl on the plate", 2, variant="r3")


class _ChatServer:
    """A local server speaking the OpenAI chat-completions protocol, scripted per test."""

    def __init__(self, answers):
        self.answers, self.requests = list(answers), []
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                outer.requests.append({"path": self.path, "body": body, "auth": self.headers.get("Authorization")})
                status, content, *delay = outer.answers.pop(0) if outer.answers else (200, '["fallback rewrite"]')
                time.sleep(delay[0] if delay else 0.0)  # a slow server
                payload = json.dumps({"choices": [{"message": {"role": "assistant", "content": content}}]}).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(payload)))
                self.end_headers()
                self.wfile.write(payload)

            def log_message(self, *args):
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()


def test_http_teacher_against_a_local_openai_compatible_server(tmp_path, monkeypatch):
    monkeypatch.setenv("RSS_TEST_KEY", "sk-secret-123")
    good = '```json\n["Set the bowl onto the plate.", "Move the bowl to the plate.", "put the bowl on the plate"]\n```'
    with _ChatServer([(500, "oops"), (200, "no list here"), (200, good)]) as srv:
        t = OpenAITeacher(srv.url, "qwen", api_key_env="RSS_TEST_KEY", cache_dir=tmp_path, backoff=0.01, retries=3)
        out = t.paraphrases("put the bowl on the plate", 2, seed=5, variant="r0")
        assert out == ["Set the bowl onto the plate.", "Move the bowl to the plate."]  # validated: the copy is dropped
        assert len(srv.requests) == 3 and srv.requests[-1]["path"] == "/v1/chat/completions"
        req = srv.requests[-1]
        assert req["auth"] == "Bearer sk-secret-123" and req["body"]["model"] == "qwen" and req["body"]["seed"] == 5
        assert "synonyms" in req["body"]["messages"][0]["content"]  # the r0 prompt
        assert t.paraphrases("put the bowl on the plate", 2, seed=5, variant="r0") == out
        assert len(srv.requests) == 3, "the second call must come from the disk cache"
        assert "sk-secret" not in repr(t) and not any("sk-secret" in p.read_text() for p in tmp_path.iterdir())


def test_http_teacher_gives_up_with_a_clear_error(tmp_path):
    with _ChatServer([(200, "[]")] * 5) as srv:
        t = OpenAITeacher(srv.url, "m", cache_dir=tmp_path, backoff=0.0, retries=2)
        with pytest.raises(TeacherError, match="no usable rewrites.*attempt 3"):
            t.paraphrases("press the button", 2)
        assert len(srv.requests) == 3
    for status in (401, 404):  # a bad key or model: asking again cannot help
        with _ChatServer([(status, "no")] * 5) as srv:
            t = OpenAITeacher(srv.url, "m", cache_dir=tmp_path, backoff=0.0, retries=3)
            with pytest.raises(TeacherError, match=f"HTTP {status}"):
                t.paraphrases("press the button", 2)
            assert len(srv.requests) == 1
    with _ChatServer([(429, "slow down"), (503, "busy"), (200, '["push the button down"]')]) as srv:
        t = OpenAITeacher(srv.url, "m", cache_dir=tmp_path, backoff=0.0, retries=3)
        assert t.paraphrases("press the button", 1) == ["push the button down"]
        assert len(srv.requests) == 3
    with pytest.raises(ValueError, match="needs a base_url"):
        OpenAITeacher(None, "m")
    with _ChatServer([(200, '["too late"]', 2.0), (200, '["hit the button"]')]) as srv:
        t = OpenAITeacher(srv.url, "m", cache_dir=tmp_path, backoff=0.0, retries=2, timeout=0.5)
        assert t.paraphrases("press the button", 1, seed=9) == ["hit the button"]  # the slow answer timed out
        assert len(srv.requests) == 2
    dead = OpenAITeacher("http://127.0.0.1:9/v1", "m", cache_dir=tmp_path, backoff=0.0, retries=1, timeout=1)
    with pytest.raises(TeacherError, match="URLError"):
        dead.paraphrases("press the button", 1)


def test_similarity_filter_with_minilm_drops_drifting_rewrites(tmp_path):
    table = {
        "put the red cube on the plate": [
            "place the red block onto the plate",
            "the weather in Lisbon is mild in spring",
            "set the red cube on the dish",
        ]
    }
    (tmp_path / "t.json").write_text(json.dumps(table))
    f = SimilarityFilter(FileTeacher(tmp_path / "t.json"), threshold=0.5)
    sims = f.similarities("put the red cube on the plate", table["put the red cube on the plate"])
    assert sims[0] > 0.5 and sims[2] > 0.5 and sims[1] < 0.2
    out = f.paraphrases("put the red cube on the plate", 2, seed=0)
    assert set(out) == {"place the red block onto the plate", "set the red cube on the dish"}
